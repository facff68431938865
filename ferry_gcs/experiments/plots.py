"""The lab's figures (matplotlib, Agg backend): Figs. 2-6 of the paper from results.json data.

Every function takes the summary dict of ``summary.summarise`` (or the stacked samples) and a
path, draws one PNG and returns the path. Nothing here computes a result.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from ferry_gcs.experiments.results import SampleTour
from ferry_gcs.experiments.summary import window_title
from ferry_gcs.plotstyle import (
    clip_limits,
    count_axis,
    legend_beside,
    plot_clipped,
    ratio_axis,
    save,
)
from sitl_sim.core import radio

__all__ = [
    "curves_figure",
    "metapolicy_figure",
    "plot_all",
    "plot_curves",
    "plot_metapolicy",
    "plot_runs",
    "plot_trajectories",
    "runs_figure",
    "trajectories_figure",
]

_STYLE = {"early": "--", "late": "-"}
_WHAT = {"energy": "energy", "length": "length", "cost": "cost (−r of eq. 7)"}


def _save(fig: Any, path: Path) -> Path:
    fig.tight_layout()
    return save(fig, path)


def curves_figure(body: dict[str, Any], key: str) -> Any:
    """Ratio to Reference vs trial (from 1), early runs dashed and late runs solid (Figs. 2-3).

    results.json holds log2 of the mean ratio per trial; the axis shows the plain ratio,
    energy and cost on a log axis, length on a linear one as in learning.png.
    Values far beyond the bulk (a CMA-ES spike) are drawn at the axis edge as ▲/▼.
    """
    fig, ax = plt.subplots(figsize=(8.5, 4.4))
    w = body["windows"]["runs"]
    what = key.split("_")[0]
    log = what != "length"
    ys = {
        (algo, win): np.exp2(np.asarray(body["curves"][algo][win][key], dtype=float))
        for algo in body["algorithms"]
        for win in _STYLE
    }
    limits = clip_limits(np.concatenate([y for y in ys.values()] or [np.ones(1)]), log=log)
    clipped = 0
    for i, algo in enumerate(body["algorithms"]):
        for win, style in _STYLE.items():
            y = ys[(algo, win)]
            clipped += plot_clipped(
                ax,
                np.arange(1, len(y) + 1),
                y,
                limits,
                style,
                color=f"C{i}",
                lw=1.3,
                label=f"{algo}, {window_title(win, w[win])}",
            )
    ratio_axis(ax, label=f"{what} / Reference", limits=limits, log=log)
    if clipped:
        ax.plot([], [], "^", color="0.3", label=f"{clipped} points beyond the axis")
    count_axis(ax, label="trial (from 1)", last=int(body["trials"]))
    ax.set_title(
        f"{body['name']}: {_WHAT[what]} vs trial, mean over "
        f"{body['experiments']} experiments × the window's runs"
    )
    legend_beside(ax, fontsize=7)
    return fig


def plot_curves(body: dict[str, Any], key: str, path: Path) -> Path:
    """Write one ``*_vs_trial.png``."""
    return _save(curves_figure(body, key), path)


def runs_figure(body: dict[str, Any]) -> Any:
    """Per run: energy of the last trials vs Reference, and the metapolicy quality (Fig. 4)."""
    fig, (ax_e, ax_q) = plt.subplots(1, 2, figsize=(12, 4.2))
    per_algo = {
        algo: np.asarray(body["per_run"][algo]["energy_ratio_last"], dtype=float)
        for algo in body["algorithms"]
    }
    limits = clip_limits(np.concatenate(list(per_algo.values()) or [np.ones(1)]), log=True)
    for i, algo in enumerate(body["algorithms"]):
        y = per_algo[algo]
        runs = np.arange(1, len(y) + 1)
        plot_clipped(ax_e, runs, y, limits, ".-" if len(y) < 30 else "-", color=f"C{i}", label=algo)
        if algo in body["metapolicy"]:
            ax_q.plot(runs, body["per_run"][algo]["quality"], color=f"C{i}", label=algo)
    ratio_axis(ax_e, label="energy / Reference", limits=limits)
    last = window_title("last21", body["windows"]["trials"]["last21"])
    ax_e.set_title(f"{body['name']}: trained energy per run, {last}")
    count_axis(ax_e, label="run (from 1)", last=int(body["runs"]))
    legend_beside(ax_e, fontsize=7)
    ax_q.axhline(0.0, color="k", lw=0.6)
    ax_q.set_title("metapolicy quality q (Autodetect steers while q > 0)")
    count_axis(ax_q, label="run (from 1)", last=int(body["runs"]))
    ax_q.set_ylabel("q [1]")
    if any(algo in body["metapolicy"] for algo in body["algorithms"]):
        legend_beside(ax_q, fontsize=7)
    else:
        ax_q.text(0.5, 0.5, "no metalearner flown", ha="center", transform=ax_q.transAxes)
    return fig


def plot_runs(body: dict[str, Any], path: Path) -> Path:
    """Write runs.png."""
    return _save(runs_figure(body), path)


def metapolicy_figure(body: dict[str, Any]) -> Any:
    """Mean metapolicy action vs dist ratio s_μ = d/d_max, early and last run (Fig. 4 middle)."""
    fig, axes = plt.subplots(1, 2, figsize=(11, 4), sharey=True)
    for i, (algo, meta) in enumerate(body["metapolicy"].items()):
        s = np.array(meta["dist_ratio"])
        for j, run in enumerate(meta["runs"]):
            act = np.array(meta["mean_action"][str(run)])
            style = "--" if j == 0 and len(meta["runs"]) > 1 else "-"
            for k, ax in enumerate(axes):
                ax.plot(s, act[:, k], style, color=f"C{i}", label=f"{algo}, after run {run}")
    for ax, name in zip(axes, ("ΔP_target", "ΔR_T"), strict=True):
        ax.axhline(0.0, color="k", lw=0.6)
        ax.axvline(1.0, color="grey", lw=0.6, ls=":")
        ax.set_xlabel("dist ratio s_μ = d / d_max  (1 = at the range limit)")
        ax.set_title(f"{body['name']}: mean metapolicy action {name}")
    axes[0].set_ylabel("mean action (> 0 raises, < 0 lowers)")
    legend_beside(axes[-1], fontsize=7)
    return fig


def plot_metapolicy(body: dict[str, Any], path: Path) -> Path:
    """Write metapolicy.png."""
    return _save(metapolicy_figure(body), path)


def _rate_field(sample: SampleTour, xs: np.ndarray, ys: np.ndarray) -> np.ndarray:
    """Best node's rate at full power in flat level flight (dorsal axis up), no interference."""
    world = sample.world
    gx, gy = np.meshgrid(xs, ys)
    px, py = gx.ravel()[:, None], gy.ravel()[:, None]
    pz = np.full_like(px, world.aircraft.altitude_m)
    up = (np.zeros_like(px), np.zeros_like(px), np.ones_like(px))
    nodes = np.array([n.position_m for n in world.nodes])
    dip = np.array([n.dipole for n in world.nodes])
    shape = (len(px), len(nodes))
    node_xyz = (
        np.broadcast_to(nodes[:, 0], shape),
        np.broadcast_to(nodes[:, 1], shape),
        np.broadcast_to(np.zeros(len(nodes)), shape),
    )
    node_axis = (
        np.broadcast_to(dip[:, 0], shape),
        np.broadcast_to(dip[:, 1], shape),
        np.broadcast_to(dip[:, 2], shape),
    )
    gain = radio.link_gain(
        (px, py, pz),
        up,
        node_xyz,
        node_axis,
        path_loss_exp=world.radio.path_loss_exp,
        d0_m=world.radio.d0_m,
    )
    snr = gain * world.radio.p_max_w / world.radio.noise_w
    rate = radio.shannon_rate_bps(snr, bandwidth_hz=world.radio.bandwidth_hz)
    return rate.max(axis=1).reshape(gx.shape)


def trajectories_figure(samples: tuple[SampleTour, ...], name: str = "") -> Any:
    """Sample tours over the level-flight rate field (Fig. 2 / Fig. 6 left)."""
    n = max(1, len(samples))
    cols = min(n, 3)
    rows = -(-n // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(5.2 * cols + 2.6, 4.6 * rows), squeeze=False)
    for ax in axes.ravel()[n:]:
        ax.set_visible(False)
    mesh = None
    for ax, sample in zip(axes.ravel(), samples, strict=False):
        world = sample.world
        pts = np.vstack([sample.x_m, sample.y_m]).T
        lo = np.minimum(pts.min(axis=0), np.minimum(world.start_m, world.end_m)) - 3.0
        hi = np.maximum(pts.max(axis=0), np.maximum(world.start_m, world.end_m)) + 3.0
        # Widen the short side to ≥ 60 % of the long one, so a single-node strip stays readable.
        mid, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
        half = np.maximum(half, 0.6 * half.max())
        lo, hi = mid - half, mid + half
        xs, ys = np.linspace(lo[0], hi[0], 120), np.linspace(lo[1], hi[1], 120)
        rate = _rate_field(sample, xs, ys)
        mesh = ax.contourf(xs, ys, rate, levels=12, cmap="Greys", alpha=0.6)
        ax.plot(sample.x_m, sample.y_m, color="C0", lw=0.6, label="flown path")
        size = 12.0 * sample.power_w / world.radio.p_max_w
        ax.scatter(
            sample.x_m,
            sample.y_m,
            s=size,
            color="C3",
            alpha=0.5,
            linewidths=0,
            label="transmitting (dot area ∝ power)",
        )
        nodes = np.array([nd.position_m for nd in world.nodes])
        ax.plot(nodes[:, 0], nodes[:, 1], "^", color="k", label="node, true position")
        ax.plot(
            sample.assumed_m[:, 0],
            sample.assumed_m[:, 1],
            "^",
            mfc="none",
            color="k",
            ms=9,
            label="node, assumed position",
        )
        ax.plot(
            sample.waypoints_m[:, 0],
            sample.waypoints_m[:, 1],
            "x",
            color="C2",
            mew=1.5,
            label="flown waypoint",
        )
        ax.plot(*world.start_m, "*", color="C1", ms=10, label="start a")
        ax.plot(*world.end_m, "s", color="C1", ms=6, label="end c")
        ax.set_aspect("equal")
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(lo[1], hi[1])
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.set_title(
            f"{sample.algorithm}" + (f" on {name}" if name else "") + ", last tour of the last run",
            fontsize=9,
        )
    fig.tight_layout(rect=(0.0, 0.0, 1.0 - 2.4 / fig.get_figwidth(), 1.0))
    if mesh is not None:
        bar = fig.colorbar(mesh, ax=axes.ravel().tolist(), fraction=0.025, pad=0.02)
        bar.set_label("best node's rate at full power, level flight [bit/s]")
        handles, labels = axes.ravel()[0].get_legend_handles_labels()
        fig.legend(handles, labels, loc="upper right", fontsize=7, frameon=True)
    return fig


def plot_trajectories(samples: tuple[SampleTour, ...], path: Path, name: str = "") -> Path:
    """Write trajectory.png (dot size ∝ power)."""
    return save(trajectories_figure(samples, name), path)


def plot_all(body: dict[str, Any], samples: tuple[SampleTour, ...], out_dir: Path) -> list[Path]:
    """Every figure into ``out_dir``; returns the files written."""
    paths = [
        plot_curves(body, "energy_log2_ratio", out_dir / "energy_vs_trial.png"),
        plot_curves(body, "length_log2_ratio", out_dir / "length_vs_trial.png"),
        plot_curves(body, "cost_log2_ratio", out_dir / "cost_vs_trial.png"),
        plot_runs(body, out_dir / "runs.png"),
    ]
    if body["metapolicy"]:
        paths.append(plot_metapolicy(body, out_dir / "metapolicy.png"))
    if samples:
        paths.append(plot_trajectories(samples, out_dir / "trajectory.png", body["name"]))
    return paths
