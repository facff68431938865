"""The run's two figures: ``learning.png`` (per-trial ratios to Reference) and ``trajectory.png``.

Both are drawn from what the run folder holds (trials.jsonl, reference.json, checkpoint.json), so
``ferry-gcs replay`` redraws them without a vehicle. Trials are numbered from 1, as on the
console. ``learning_figure`` and ``trajectory_figure`` return the matplotlib figure (the tests
read titles, labels and data from it); ``plot_*`` write the PNG.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from ferry_gcs.plotstyle import (
    clip_limits,
    count_axis,
    legend_beside,
    plot_clipped,
    ratio_axis,
    save,
)

__all__ = [
    "LearningSeries",
    "TrajectoryView",
    "learning_figure",
    "plot_learning",
    "plot_trajectory",
    "trajectory_figure",
]


@dataclass(frozen=True, slots=True, kw_only=True)
class LearningSeries:
    """What learning.png shows: one value per trial, trials numbered from 1."""

    trial: Sequence[int]
    """1-based trial numbers."""
    energy_ratio: Sequence[float]
    length_ratio: Sequence[float]
    overrun: Sequence[bool]
    d_max_ratio: float
    """d_max / the Reference tour's length."""
    reference_energy_j: float
    reference_length_m: float
    algorithm: str
    mission: str


def learning_figure(s: LearningSeries) -> Any:
    """Energy / Reference (log axis in plain ratios) and length / Reference per trial."""
    idx = np.asarray(s.trial, dtype=int)
    energy = np.asarray(s.energy_ratio, dtype=float)
    length = np.asarray(s.length_ratio, dtype=float)
    over = np.asarray(s.overrun, dtype=bool)
    fig, (ax_e, ax_d) = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    lim_e = clip_limits(energy, log=True)
    n_e = plot_clipped(ax_e, idx, energy, lim_e, ".-", lw=0.8, label="tour")
    ratio_axis(ax_e, label="energy / Reference", limits=lim_e)
    ax_e.plot([], [], "k-", lw=0.6, label="Reference = 1")
    if n_e:
        ax_e.plot([], [], "^", color="C0", label=f"{n_e} beyond the axis")
    ax_e.set_title(
        f"{s.algorithm} on {s.mission}: {len(idx)} tours vs Reference "
        f"({s.reference_energy_j:.4g} J, {s.reference_length_m:.4g} m)"
    )
    legend_beside(ax_e)
    lim_d = clip_limits(length, log=False, include=(1.0, s.d_max_ratio))
    n_d = plot_clipped(ax_d, idx, length, lim_d, ".-", lw=0.8, color="tab:green", label="tour")
    ratio_axis(ax_d, label="length / Reference", limits=lim_d, log=False)
    ax_d.axhline(
        s.d_max_ratio,
        color="tab:red",
        lw=0.8,
        ls="--",
        label=f"d_max = {s.d_max_ratio:.3g} × Reference",
    )
    if over.any():
        ax_d.plot(
            idx[over],
            np.clip(length[over], *lim_d),
            "x",
            color="tab:red",
            ms=8,
            label=f"overrun ({int(over.sum())})",
        )
    if n_d:
        ax_d.plot([], [], "^", color="tab:green", label=f"{n_d} beyond the axis")
    count_axis(ax_d, label="trial (tour number, from 1)", last=int(idx.max()) if len(idx) else 1)
    legend_beside(ax_d)
    fig.tight_layout()
    return fig


def plot_learning(path: Path, series: LearningSeries) -> Path:
    """Write learning.png."""
    return save(learning_figure(series), path)


@dataclass(frozen=True, slots=True, kw_only=True)
class TrajectoryView:
    """What trajectory.png shows [m, the mission's local ENU frame]."""

    tracks: Mapping[str, Sequence[Sequence[float]]]
    """Label -> flown (east, north) fixes as the GCS received them, in drawing order."""
    nodes_assumed_m: Sequence[Sequence[float]]
    nodes_true_m: Sequence[Sequence[float]] | None
    """From the run's world file when the GCS can read one (bundled SITL), else None."""
    learned_m: Sequence[Sequence[float]]
    """θ_w after the last tour (the waypoints the learner would fly without exploration)."""
    flown_m: Sequence[Sequence[float]]
    """The waypoints the last tour flew: θ_w + its exploration draw, clamped into the fence."""
    loiter_radius_m: float
    start_m: Sequence[float]
    end_m: Sequence[float]
    fence_polygon_m: Sequence[Sequence[float]] = ()
    fence_radius_m: float | None = None
    title: str = ""
    node_ids: Sequence[str] = field(default_factory=tuple)


def trajectory_figure(v: TrajectoryView) -> Any:
    """Tracks, nodes (assumed and true), learned and flown waypoints, loiters and the fence.

    When the waypoints and nodes sit in a small part of the tour, a second panel zooms on them
    (the loiters are where the energy is saved or spent).
    """
    flown = np.asarray(v.flown_m, dtype=float).reshape(-1, 2)
    learned = np.asarray(v.learned_m, dtype=float).reshape(-1, 2)
    assumed = np.asarray(v.nodes_assumed_m, dtype=float).reshape(-1, 2)
    true = (
        np.asarray(v.nodes_true_m, dtype=float).reshape(-1, 2)
        if v.nodes_true_m is not None
        else np.empty((0, 2))
    )
    tracks = [np.asarray(t, dtype=float).reshape(-1, 2) for t in v.tracks.values()]
    every = np.vstack([flown, learned, assumed, true, [v.start_m, v.end_m], *tracks])
    lo, hi = every.min(axis=0), every.max(axis=0)
    # The fence is framed too when that keeps the tour at a third of the view or more (how
    # close the learned tours came to it is worth seeing); a farther fence is only named.
    fence = _fence_points(v)
    fence_in_view = bool(len(fence)) and bool(
        np.max(np.ptp(np.vstack([every, fence]), axis=0)) <= 3.0 * np.max(hi - lo)
    )
    if fence_in_view:
        lo, hi = np.minimum(lo, fence.min(axis=0)), np.maximum(hi, fence.max(axis=0))
    focus = np.vstack([flown, learned, assumed, true])
    f_lo = focus.min(axis=0) - 1.6 * v.loiter_radius_m
    f_hi = focus.max(axis=0) + 1.6 * v.loiter_radius_m
    zoom = bool(np.max(f_hi - f_lo) < 0.4 * np.max(hi - lo))
    fig, axes = plt.subplots(
        1,
        2 if zoom else 1,
        figsize=(13 if zoom else 8.5, 5.5),
        squeeze=False,
        gridspec_kw={"width_ratios": [1.6, 1]} if zoom else None,
    )
    for k, ax in enumerate(axes[0]):
        _draw_trajectory(
            ax,
            v,
            flown=flown,
            learned=learned,
            assumed=assumed,
            true=true if v.nodes_true_m is not None else None,
            labels=k == 0,
            fence_note="" if fence_in_view else " (beyond this view)",
        )
        if k == 0:
            # The short side at least half the long one: a one-node strip stays readable.
            mid, half = 0.5 * (lo + hi), 0.53 * (hi - lo)
            half = np.maximum(half, 0.5 * half.max())
            ax.set_xlim(mid[0] - half[0], mid[0] + half[0])
            ax.set_ylim(mid[1] - half[1], mid[1] + half[1])
        else:
            half = 0.5 * float(np.max(f_hi - f_lo))
            mid = 0.5 * (f_lo + f_hi)
            ax.set_xlim(mid[0] - half, mid[0] + half)
            ax.set_ylim(mid[1] - half, mid[1] + half)
            ax.set_title("zoom on the loiters")
            axes[0][0].indicate_inset(
                [mid[0] - half, mid[1] - half, 2 * half, 2 * half], ax, edgecolor="0.4"
            )
    fig.suptitle(v.title)
    handles, labels = axes[0][0].get_legend_handles_labels()
    legend_beside(axes[0][-1], handles=handles, labels=labels)
    fig.tight_layout()
    return fig


def _draw_trajectory(
    ax: Any,
    v: TrajectoryView,
    *,
    flown: np.ndarray,
    learned: np.ndarray,
    assumed: np.ndarray,
    true: np.ndarray | None,
    labels: bool,
    fence_note: str,
) -> None:
    def lab(text: str) -> str | None:
        return text if labels else None

    styles = [("tab:grey", 0.9), ("tab:blue", 1.2)]
    for k, (name, track) in enumerate(v.tracks.items()):
        xy = np.asarray(track, dtype=float).reshape(-1, 2)
        color, lw = styles[min(k, len(styles) - 1)]
        if len(xy):
            ax.plot(
                xy[:, 0],
                xy[:, 1],
                lw=lw,
                color=color,
                label=lab(f"{name}: flown path ({len(xy)} fixes)"),
            )
    for k, (x, y) in enumerate(flown):
        ax.add_patch(
            plt.Circle(
                (x, y),
                v.loiter_radius_m,
                fill=False,
                ls=":",
                color="tab:blue",
                lw=0.8,
                label=lab("commanded loiter circle") if k == 0 else None,
            )
        )
    ax.plot(
        assumed[:, 0],
        assumed[:, 1],
        "^",
        mfc="none",
        mec="k",
        ms=10,
        label=lab("node, assumed position (mission)"),
    )
    if true is not None:
        ax.plot(
            true[:, 0], true[:, 1], "^", color="k", ms=6, label=lab("node, true position (world)")
        )
    for nid, (x, y) in zip(v.node_ids, assumed, strict=False):
        ax.annotate(nid, (x, y), textcoords="offset points", xytext=(6, 6), fontsize=8)
    ax.plot(
        learned[:, 0],
        learned[:, 1],
        "r+",
        ms=12,
        mew=1.5,
        label=lab("learned waypoint θ_w (after the last tour)"),
    )
    ax.plot(
        flown[:, 0],
        flown[:, 1],
        "x",
        color="tab:blue",
        ms=8,
        mew=1.5,
        label=lab("flown waypoint (θ_w + exploration noise)"),
    )
    ax.plot(*v.start_m, "gs", label=lab("start a"))
    ax.plot(*v.end_m, "bs", label=lab("end c"))
    if len(v.fence_polygon_m):
        poly = np.asarray(v.fence_polygon_m, dtype=float).reshape(-1, 2)
        closed = np.vstack([poly, poly[:1]])
        ax.plot(
            closed[:, 0],
            closed[:, 1],
            "-",
            color="tab:orange",
            lw=1.0,
            label=lab("geofence polygon" + fence_note),
        )
    if v.fence_radius_m is not None:
        ax.add_patch(
            plt.Circle(
                (0.0, 0.0),
                v.fence_radius_m,
                fill=False,
                color="tab:orange",
                ls="--",
                lw=1.0,
                label=lab(f"geofence radius {v.fence_radius_m:g} m" + fence_note),
            )
        )
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel("east of the mission origin [m]")
    ax.set_ylabel("north of the mission origin [m]")


def _fence_points(v: TrajectoryView) -> np.ndarray:
    """The fence's extreme points [m]: the polygon's corners and the radius circle's box."""
    points = [np.asarray(v.fence_polygon_m, dtype=float).reshape(-1, 2)]
    if v.fence_radius_m is not None:
        r = float(v.fence_radius_m)
        points.append(np.array([[-r, -r], [r, r]]))
    return np.vstack(points)


def plot_trajectory(path: Path, view: TrajectoryView) -> Path:
    """Write trajectory.png."""
    return save(trajectory_figure(view), path)
