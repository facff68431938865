"""The run folder: trials.jsonl (one fsync'd line per tour), atomic checkpoints, resume.

Layout::

    RUN_DIR/mission.yaml      the mission as resolved (d_max, learner settings, world path)
    RUN_DIR/command.txt       the command line that started the run (one line per start/resume)
    RUN_DIR/seeds.json        {"gcs": S, "sitl": S or null}: a trial is reproducible from both
    RUN_DIR/reference.json    the Reference tour flown first (not a trial)
    RUN_DIR/trials.jsonl      one JSON object per completed trial, appended then fsync'd
    RUN_DIR/checkpoint.json   the agent state after the last trial, written tmp+fsync+rename
    RUN_DIR/faults.jsonl      one line per failed attempt (tour id, attempt, kind, reason):
                              implausible reports, replays and link faults, never learned
    RUN_DIR/traffic.tlog      every MAVLink packet both ways
    RUN_DIR/metrics.csv       one row per trial
    RUN_DIR/learning.png, trajectory.png

Crash safety: a trial is *done* once its line is in trials.jsonl. The checkpoint may lag that
line by one trial (a crash between the append and the rename); ``RunStore.open`` reports both
counts and the daemon re-derives the missing checkpoint by re-observing the logged report. A torn
last line (a crash inside ``write``) is cut off, so the tour is flown again.

``write_checkpoint(..., background=True)`` serialises the checkpoint at once and leaves the
write (tmp + fsync + rename + directory fsync, ~10 ms on a loaded disk) to a thread, so it
overlaps the next tour's flight. Every other access to the folder first waits for that write
(``flush``), so the lag stays at most the one trial that resume already handles.
"""

from __future__ import annotations

import json
import logging
import os
import shlex
import threading
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TypeVar

from ferry_gcs.config import MissionSpec, dump_mission
from ferry_gcs.daemon.records import Checkpoint, ReferenceTour, TrialRecord
from ferry_gcs.errors import ConfigError

__all__ = ["ResumePoint", "RunStore", "atomic_write_text", "first_nan", "read_trials"]

log = logging.getLogger(__name__)
T = TypeVar("T")

TRIALS = "trials.jsonl"
CHECKPOINT = "checkpoint.json"
REFERENCE = "reference.json"
SEEDS = "seeds.json"
COMMAND = "command.txt"
MISSION = "mission.yaml"
TLOG = "traffic.tlog"
FAULTS = "faults.jsonl"
METRICS = "metrics.csv"


def _fsync_dir(path: Path) -> None:
    # The rename itself is only durable once the directory entry is on disk.
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def atomic_write_text(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` so that a reader sees the old or the new file, never a mix."""
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "w", encoding="utf-8") as fh:
        fh.write(text)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)
    _fsync_dir(path.parent)


def read_trials(path: Path, *, repair: bool = False) -> list[TrialRecord]:
    """Every complete trial record in a trials.jsonl, in order.

    A last line without its newline or that does not parse is a torn write from a crash: it is
    ignored, and with ``repair=True`` cut off the file so the next append starts clean. A bad line
    anywhere else, or a complete line that is not a trial record, is corruption and raises
    ``ConfigError``.
    """
    if not path.exists():
        return []
    raw = path.read_bytes()
    records: list[TrialRecord] = []
    good_bytes = 0
    lines = raw.split(b"\n")
    for i, line in enumerate(lines):
        last = i == len(lines) - 1
        if last and not line:
            break
        try:
            if last:
                raise ValueError("no newline")
            rec = json.loads(line)
        except ValueError:
            if not last:
                raise ConfigError(f"{path}: line {i + 1}: not a JSON trial record") from None
            log.warning("%s: dropping a torn last line (%d bytes)", path, len(line))
            break
        records.append(_trial_record(rec, f"{path}: line {i + 1}"))
        good_bytes += len(line) + 1
    if repair and good_bytes < len(raw):
        with open(path, "r+b") as fh:
            fh.truncate(good_bytes)
            os.fsync(fh.fileno())
    return records


def _trial_record(data: Any, where: str) -> TrialRecord:
    try:
        if not isinstance(data, dict):
            raise TypeError("not a JSON object")
        return TrialRecord.from_dict(data)
    except KeyError as exc:
        raise ConfigError(f"{where}: not a trial record (no {exc})") from None
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"{where}: not a trial record ({exc})") from None


@dataclass(frozen=True, slots=True, kw_only=True)
class ResumePoint:
    """What a run folder holds when a run (re)starts."""

    trials: tuple[TrialRecord, ...]
    """Completed trial records, in order."""
    checkpoint: Checkpoint | None
    """The last checkpoint, or None before the first trial."""
    reference: ReferenceTour | None
    """The Reference tour record, or None if it was not flown yet."""


class RunStore:
    """One run folder. Creates it fresh, or opens it for ``--resume``.

    Parameters
    ----------
    path : Path
        The run folder.
    """

    def __init__(self, path: Path) -> None:
        self.path = Path(path)
        self._writer: threading.Thread | None = None
        self._write_error: BaseException | None = None

    def flush(self) -> None:
        """Wait for a background checkpoint write; re-raise its error (e.g. ``OSError``)."""
        writer, self._writer = self._writer, None
        if writer is not None:
            writer.join()
        error, self._write_error = self._write_error, None
        if error is not None:
            raise error

    def _write_in_background(self, path: Path, text: str) -> None:
        def write() -> None:
            try:
                atomic_write_text(path, text)
            except BaseException as exc:  # handed to the next flush(), in the daemon's thread
                self._write_error = exc

        self._writer = threading.Thread(target=write, name="checkpoint-writer")
        self._writer.start()

    def file(self, name: str) -> Path:
        """The path of a file in the run folder."""
        return self.path / name

    # -- starting --------------------------------------------------------------------------
    def create(
        self, *, mission: MissionSpec, command: Sequence[str], seeds: Mapping[str, Any]
    ) -> None:
        """Start a new run: refuse a folder that already holds one (that needs --resume).

        ``seeds`` holds ``gcs`` (the agent's seed), ``sitl`` (None when unknown), ``algorithm``.
        seeds.json is what makes the folder a run (``--resume`` looks for it), so it is
        written after mission.yaml: a crash in between leaves a folder that starts afresh.
        """
        self.check_new()
        self.path.mkdir(parents=True, exist_ok=True)
        dump_mission(mission, self.file(MISSION), header="resolved by ferry-gcs run")
        atomic_write_text(self.file(SEEDS), json.dumps(dict(seeds), indent=2) + "\n")
        self.file(COMMAND).write_text(_command_line(command) + "\n", encoding="utf-8")

    def check_new(self) -> None:
        """``ConfigError`` when the folder already holds a run (that needs --resume).

        A fresh ``ferry-gcs run`` checks this before it opens any link, and writes the
        run only once the vehicle's nodes are mapped (a mission that does not match the
        vehicle then leaves no run behind for ``--resume`` to pick up).
        """
        if any(self.file(n).exists() for n in (SEEDS, TRIALS, CHECKPOINT)):
            raise ConfigError(f"{self.path}: run folder already holds a run (use --resume)")

    def resume(self, *, command: Sequence[str]) -> ResumePoint:
        """Open an existing run folder; cut a torn last trial line; note the command."""
        if not self.file(SEEDS).exists():
            raise ConfigError(
                f"{self.path}: not a run folder (no {SEEDS}); start it without --resume"
            )
        with open(self.file(COMMAND), "a", encoding="utf-8") as fh:
            fh.write(_command_line(command) + "\n")
        trials = read_trials(self.file(TRIALS), repair=True)
        return ResumePoint(
            trials=tuple(trials), checkpoint=self.checkpoint(), reference=self.reference()
        )

    def seeds(self) -> dict[str, Any]:
        """The run's seeds."""
        data = self.read_json(SEEDS)
        if data is None:
            raise ConfigError(f"{self.file(SEEDS)}: missing")
        return data

    # -- per trial --------------------------------------------------------------------------
    def append_trial(self, record: TrialRecord) -> None:
        """Append one trial record as one line and fsync it: from now on the trial is done."""
        line = json.dumps(record.to_dict(), separators=(",", ":"), allow_nan=True) + "\n"
        self.flush()
        with open(self.file(TRIALS), "a", encoding="utf-8") as fh:
            fh.write(line)
            fh.flush()
            os.fsync(fh.fileno())

    def append_fault(self, fault: Mapping[str, Any]) -> None:
        """Append one failed attempt to faults.jsonl (why nothing was learned from it)."""
        line = json.dumps(dict(fault), separators=(",", ":"), allow_nan=False) + "\n"
        self.flush()
        with open(self.file(FAULTS), "a", encoding="utf-8") as fh:
            fh.write(line)
            fh.flush()
            os.fsync(fh.fileno())

    def write_checkpoint(self, checkpoint: Checkpoint, *, background: bool = False) -> None:
        """Replace checkpoint.json atomically; ``background``: return before it is on disk.

        The text is made now either way, so later changes of the agent state do not reach it.
        A NaN anywhere in it is refused (``ValueError`` naming where: a bug, since reports are
        checked before they are learned): a NaN θ would resume as NaN for good. Infinities
        stay legal (Half-power's R_T is −inf).
        """
        data = checkpoint.to_dict()
        where = first_nan(data)
        if where is not None:
            raise ValueError(f"{self.file(CHECKPOINT)}: refusing to write NaN at {where}")
        text = json.dumps(data, indent=1) + "\n"
        self.flush()
        if background:
            self._write_in_background(self.file(CHECKPOINT), text)
        else:
            atomic_write_text(self.file(CHECKPOINT), text)

    def write_reference(self, reference: ReferenceTour) -> None:
        """Record the Reference tour (atomically: a half-written one is flown again)."""
        self.flush()
        atomic_write_text(self.file(REFERENCE), json.dumps(reference.to_dict(), indent=1) + "\n")

    def trials(self) -> list[TrialRecord]:
        """Every complete trial record."""
        self.flush()
        return read_trials(self.file(TRIALS))

    def reference(self) -> ReferenceTour | None:
        """reference.json, or None before the Reference tour was flown."""
        data = self.read_json(REFERENCE)
        return (
            None
            if data is None
            else _typed(ReferenceTour.from_dict, data, self.file(REFERENCE), "Reference tour")
        )

    def checkpoint(self) -> Checkpoint | None:
        """checkpoint.json, or None before the first trial."""
        data = self.read_json(CHECKPOINT)
        return (
            None
            if data is None
            else _typed(Checkpoint.from_dict, data, self.file(CHECKPOINT), "checkpoint")
        )

    def read_json(self, name: str) -> dict[str, Any] | None:
        """A JSON file of the run folder, or None when absent."""
        self.flush()
        path = self.file(name)
        if not path.exists():
            return None
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
        except ValueError as exc:
            raise ConfigError(f"{path}: not valid JSON ({exc})") from None
        if not isinstance(data, dict):
            raise ConfigError(f"{path}: expected a JSON object")
        return data


def _typed(
    from_dict: Callable[[dict[str, Any]], T], data: dict[str, Any], path: Path, what: str
) -> T:
    try:
        return from_dict(data)
    except KeyError as exc:
        raise ConfigError(f"{path}: not a {what} (no {exc})") from None
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"{path}: {exc}") from None


def first_nan(x: Any, path: str = "") -> str | None:
    """The JSON path of the first NaN in ``x`` (dicts, lists, floats), or None."""
    if isinstance(x, float):
        return path or "." if x != x else None
    if isinstance(x, Mapping):
        items: Any = ((f"{path}.{k}", v) for k, v in x.items())
    elif isinstance(x, list | tuple):
        items = ((f"{path}[{i}]", v) for i, v in enumerate(x))
    else:
        return None
    for sub, v in items:
        found = first_nan(v, sub)
        if found is not None:
            return found
    return None


def _command_line(argv: Sequence[str]) -> str:
    return " ".join(shlex.quote(a) for a in argv)
