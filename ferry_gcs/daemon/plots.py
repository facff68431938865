"""The run's two figures: ``learning.png`` (per-trial ratios to Reference) and ``trajectory.png``.

Both are drawn from what the run folder holds (trials.jsonl, reference.json, checkpoint.json), so
``ferry-gcs replay`` redraws them without a vehicle. Matplotlib runs headless (Agg).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

__all__ = ["plot_learning", "plot_trajectory"]


def plot_learning(path: Path, trials: Sequence[dict[str, Any]], reference: dict[str, Any],
                  *, d_max_m: float) -> None:
    """log2(energy / Reference) and length / Reference per trial, overruns marked."""
    idx = np.array([t["trial"] for t in trials], dtype=int)
    energy_ratio = np.array([t["summary"]["energy_ratio"] for t in trials], dtype=float)
    length_ratio = np.array([t["summary"]["length_ratio"] for t in trials], dtype=float)
    over = np.array([t["summary"]["overrun"] for t in trials], dtype=bool)
    fig, (ax_e, ax_d) = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
    ax_e.plot(idx, np.log2(energy_ratio), ".-", lw=0.8, label="trial")
    ax_e.axhline(0.0, color="k", lw=0.6)
    ax_e.set_ylabel("log2(energy / Reference)")
    ax_e.set_title(f"Reference: {reference['energy_j']:.4g} J, {reference['length_m']:.4g} m")
    ax_d.plot(idx, length_ratio, ".-", lw=0.8, color="tab:green")
    ax_d.axhline(d_max_m / reference["length_m"], color="tab:red", lw=0.8, ls="--", label="d_max")
    if over.any():
        ax_d.plot(idx[over], length_ratio[over], "x", color="tab:red", label="overrun")
    ax_d.set_ylabel("length / Reference")
    ax_d.set_xlabel("trial")
    ax_d.legend(loc="best", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_trajectory(path: Path, tracks: dict[str, Sequence[Sequence[float]]],
                    *, nodes_m: Sequence[Sequence[float]], waypoints_m: Sequence[Sequence[float]],
                    start_m: Sequence[float], end_m: Sequence[float]) -> None:
    """The flown tracks [m, local ENU] as the GCS received them, with nodes and waypoints."""
    fig, ax = plt.subplots(figsize=(6, 6))
    for label, track in tracks.items():
        xy = np.asarray(track, dtype=float).reshape(-1, 2)
        if len(xy):
            ax.plot(xy[:, 0], xy[:, 1], lw=0.9, label=f"{label} ({len(xy)} fixes)")
    nodes = np.asarray(nodes_m, dtype=float).reshape(-1, 2)
    wps = np.asarray(waypoints_m, dtype=float).reshape(-1, 2)
    ax.plot(nodes[:, 0], nodes[:, 1], "k^", label="node (assumed)")
    ax.plot(wps[:, 0], wps[:, 1], "r+", ms=10, label="learned waypoint")
    ax.plot(*start_m, "gs", label="start a")
    ax.plot(*end_m, "bs", label="end c")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("east [m]")
    ax.set_ylabel("north [m]")
    ax.legend(loc="best", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
