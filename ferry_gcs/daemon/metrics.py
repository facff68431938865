"""Metrics kept apart from diagnostics (SB3 style): ``record(key, value)`` then ``dump(step)``.

Rows go to ``metrics.csv``; the header is fixed by the first dump. metrics.csv is derived data:
on ``--resume`` the daemon starts it afresh from trials.jsonl (``reset``), so a crash between
the trial's line and its metrics row never leaves a gap or a duplicate.
"""

from __future__ import annotations

import csv
from pathlib import Path

__all__ = ["MetricsWriter"]


class MetricsWriter:
    """Accumulates ``trial/…``, ``learner/…`` and ``meta/…`` values; writes one CSV row per
    step."""

    def __init__(self, path: Path) -> None:
        self.path = Path(path)
        self._row: dict[str, float] = {}
        self._header: list[str] | None = None
        if self.path.exists() and self.path.stat().st_size > 0:
            with open(self.path, newline="", encoding="utf-8") as fh:
                self._header = next(csv.reader(fh), None)

    def reset(self) -> None:
        """Start the file afresh (the caller then re-dumps every logged trial)."""
        self.path.unlink(missing_ok=True)
        self._header = None
        self._row = {}

    def record(self, key: str, value: float) -> None:
        """Set ``key`` for the row being built."""
        self._row[key] = float(value)

    def dump(self, *, step: int) -> None:
        """Write the row built since the last dump, keyed by ``step`` (the trial index)."""
        row = {"step": float(step), **self._row}
        self._row = {}
        new = self._header is None
        if new:
            self._header = list(row)
        assert self._header is not None
        with open(self.path, "a", newline="", encoding="utf-8") as fh:
            writer = csv.DictWriter(fh, fieldnames=self._header, extrasaction="ignore")
            if new:
                writer.writeheader()
            writer.writerow({k: row.get(k, "") for k in self._header})
