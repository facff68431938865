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
from sitl_sim.core import radio

__all__ = ["plot_all", "plot_curves", "plot_metapolicy", "plot_runs", "plot_trajectories"]

_STYLE = {"early": "--", "late": "-"}
_DPI = 110


def _save(fig: Any, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=_DPI)
    plt.close(fig)
    return path


def plot_curves(body: dict[str, Any], key: str, path: Path) -> Path:
    """log2(ratio to Reference) vs trial, early runs dashed and late runs solid (Figs. 2-3)."""
    fig, ax = plt.subplots(figsize=(7, 4.2))
    w = body["windows"]["runs"]
    for i, algo in enumerate(body["algorithms"]):
        color = f"C{i}"
        for win, style in _STYLE.items():
            y = body["curves"][algo][win][key]
            ax.plot(np.arange(1, len(y) + 1), y, style, color=color, lw=1.3,
                    label=f"{algo} (runs {w[win][0]}–{w[win][1]})")
    ax.axhline(0.0, color="k", lw=0.6)
    ax.set_xlabel("trial")
    what = key.split("_")[0]
    ax.set_ylabel(f"log2({what} / Reference)")
    ax.set_title(f"{body['name']}: {what} vs trial ({body['experiments']} experiments)")
    ax.legend(fontsize=7, ncol=2)
    return _save(fig, path)


def plot_runs(body: dict[str, Any], path: Path) -> Path:
    """Per run: energy of the last trials vs Reference, and the metapolicy quality (Fig. 4)."""
    fig, (ax_e, ax_q) = plt.subplots(1, 2, figsize=(10, 4))
    for i, algo in enumerate(body["algorithms"]):
        per = body["per_run"][algo]
        runs = np.arange(1, len(per["energy_ratio_last"]) + 1)
        ax_e.plot(runs, np.log2(per["energy_ratio_last"]), color=f"C{i}", label=algo)
        if algo in body["metapolicy"]:
            ax_q.plot(runs, per["quality"], color=f"C{i}", label=algo)
    last = body["windows"]["trials"]["last21"]
    ax_e.set_title(f"trained performance (trials {last[0]}–{last[1]}) over runs")
    ax_e.set_xlabel("run")
    ax_e.set_ylabel("log2(energy / Reference)")
    ax_e.legend(fontsize=7)
    ax_q.axhline(0.0, color="k", lw=0.6)
    ax_q.set_title("metapolicy quality q (Autodetect steers while q > 0)")
    ax_q.set_xlabel("run")
    if any(algo in body["metapolicy"] for algo in body["algorithms"]):
        ax_q.legend(fontsize=7)
    else:
        ax_q.text(0.5, 0.5, "no metalearner flown", ha="center", transform=ax_q.transAxes)
    return _save(fig, path)


def plot_metapolicy(body: dict[str, Any], path: Path) -> Path:
    """Mean metapolicy action vs dist ratio s_μ = d/d_max, early and last run (Fig. 4 middle)."""
    fig, axes = plt.subplots(1, 2, figsize=(10, 4), sharey=True)
    for i, (algo, meta) in enumerate(body["metapolicy"].items()):
        s = np.array(meta["dist_ratio"])
        for j, run in enumerate(meta["runs"]):
            act = np.array(meta["mean_action"][str(run)])
            style = "--" if j == 0 and len(meta["runs"]) > 1 else "-"
            for k, ax in enumerate(axes):
                ax.plot(s, act[:, k], style, color=f"C{i}", label=f"{algo} run {run}")
    for ax, name in zip(axes, ("ΔP_target", "ΔR_T"), strict=True):
        ax.axhline(0.0, color="k", lw=0.6)
        ax.axvline(1.0, color="grey", lw=0.6, ls=":")
        ax.set_xlabel("dist ratio s_μ = d / d_max")
        ax.set_title(f"mean metapolicy action {name}")
        ax.legend(fontsize=7)
    return _save(fig, path)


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
    node_xyz = tuple(np.broadcast_to(c, shape) for c in (nodes[:, 0], nodes[:, 1],
                                                            np.zeros(len(nodes))))
    node_axis = tuple(np.broadcast_to(dip[:, k], shape) for k in range(3))
    gain = radio.link_gain((px, py, pz), up, node_xyz, node_axis,  # type: ignore[arg-type]
                           path_loss_exp=world.radio.path_loss_exp, d0_m=world.radio.d0_m)
    snr = gain * world.radio.p_max_w / world.radio.noise_w
    rate = radio.shannon_rate_bps(snr, bandwidth_hz=world.radio.bandwidth_hz)
    return rate.max(axis=1).reshape(gx.shape)


def plot_trajectories(samples: tuple[SampleTour, ...], path: Path) -> Path:
    """Sample tours over the level-flight rate field (Fig. 2 / Fig. 6 left); dot size ∝ power."""
    n = max(1, len(samples))
    cols = min(n, 3)
    rows = -(-n // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(5.0 * cols, 4.2 * rows), squeeze=False)
    for ax in axes.ravel()[n:]:
        ax.set_visible(False)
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
        ax.contourf(xs, ys, _rate_field(sample, xs, ys), levels=12, cmap="Greys", alpha=0.6)
        ax.plot(sample.x_m, sample.y_m, color="C0", lw=0.6)
        size = 12.0 * sample.power_w / world.radio.p_max_w
        ax.scatter(sample.x_m, sample.y_m, s=size, color="C3", alpha=0.5, linewidths=0)
        nodes = np.array([nd.position_m for nd in world.nodes])
        ax.plot(nodes[:, 0], nodes[:, 1], "^", color="k", label="node")
        ax.plot(sample.assumed_m[:, 0], sample.assumed_m[:, 1], "^", mfc="none", color="k",
                label="assumed")
        ax.plot(sample.waypoints_m[:, 0], sample.waypoints_m[:, 1], "x", color="C2",
                label="waypoint")
        ax.plot(*world.start_m, "*", color="C1", ms=10, label="start")
        ax.set_aspect("equal")
        ax.set_title(sample.algorithm)
        ax.legend(fontsize=6, loc="best")
    return _save(fig, path)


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
        paths.append(plot_trajectories(samples, out_dir / "trajectory.png"))
    return paths
