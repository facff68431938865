"""Figures that explain themselves: titles, labels, trial numbering and clipping, read back
from the matplotlib figure objects (the PNG is what a user sees; the figure is what it holds)."""

from __future__ import annotations

from typing import Any

import matplotlib
import numpy as np
import pytest

matplotlib.use("Agg")
import matplotlib.pyplot as plt

from ferry_gcs.daemon.plots import (
    LearningSeries,
    TrajectoryView,
    learning_figure,
    trajectory_figure,
)
from ferry_gcs.experiments import plots as lab_plots
from ferry_gcs.experiments.results import SampleTour
from ferry_gcs.experiments.summary import window_title
from ferry_gcs.plotstyle import clip_limits
from sitl_sim.core.problems import generate_problem


@pytest.fixture(autouse=True)
def _close_figures() -> Any:
    yield
    plt.close("all")


def _series(n: int = 40, spike_at: int | None = None) -> LearningSeries:
    rng = np.random.default_rng(3)
    energy = 0.5 + 0.05 * rng.standard_normal(n)
    if spike_at is not None:
        energy[spike_at] = 40.0
    return LearningSeries(
        trial=list(range(1, n + 1)),
        energy_ratio=energy.tolist(),
        length_ratio=(1.6 + 0.1 * rng.standard_normal(n)).tolist(),
        overrun=[k == 7 for k in range(n)],
        d_max_ratio=2.0,
        reference_energy_j=4714.7,
        reference_length_m=59.5,
        algorithm="transfer",
        mission="single-node-s1",
    )


def _tick_labels(ax: Any) -> list[str]:
    ax.figure.canvas.draw()
    return [t.get_text() for t in ax.get_yticklabels() if t.get_text()]


def test_learning_figure_names_the_run_and_numbers_trials_from_one() -> None:
    fig = learning_figure(_series())
    ax_e, ax_d = fig.axes
    title = ax_e.get_title()
    assert "transfer" in title and "single-node-s1" in title and "40 tours" in title
    assert ax_e.get_ylabel() == "energy / Reference (log scale)"
    assert ax_e.get_yscale() == "log"
    assert ax_d.get_ylabel() == "length / Reference"
    assert "trial" in ax_d.get_xlabel() and "from 1" in ax_d.get_xlabel()
    x = ax_e.lines[0].get_xdata()
    assert x[0] == 1 and x[-1] == 40
    assert [int(t) for t in ax_d.get_xticks()] == [1, 5, 10, 15, 20, 25, 30, 35, 40]
    # plain ratios on the tick labels, not log2 exponents
    labels = _tick_labels(ax_e)
    assert "1" in labels and all(float(t) > 0 for t in labels)
    assert any(t.startswith("0.") for t in labels)
    # the legends sit right of the axes, off the data
    for ax in (ax_e, ax_d):
        box = ax.get_legend().get_window_extent()
        assert box.x0 >= ax.get_window_extent().x1
    legend_d = [t.get_text() for t in ax_d.get_legend().get_texts()]
    assert "d_max = 2 × Reference" in legend_d and "overrun (1)" in legend_d


def test_a_spike_is_clipped_with_a_mark_and_does_not_flatten_the_rest() -> None:
    fig = learning_figure(_series(spike_at=12))
    ax_e = fig.axes[0]
    _lo, hi = ax_e.get_ylim()
    assert hi < 2.0  # the bulk is near 0.5; the 40x spike did not set the axis
    line = ax_e.lines[0]
    assert line.get_ydata()[12] == pytest.approx(hi)
    marks = [ln for ln in ax_e.lines if ln.get_marker() == "^" and len(ln.get_xdata())]
    assert len(marks) == 1 and list(marks[0].get_xdata()) == [13]
    assert "1 beyond the axis" in [t.get_text() for t in ax_e.get_legend().get_texts()]


def test_clip_limits_keep_reference_and_cut_only_far_outliers() -> None:
    values = np.r_[np.linspace(0.4, 0.6, 50), 30.0]
    lo, hi = clip_limits(values, log=True)
    assert lo < 0.4 and 1.0 < hi < 2.0
    lo, hi = clip_limits(np.linspace(0.4, 0.6, 50), log=True)
    assert hi > 1.0  # Reference = 1 is always on the axis
    lo, hi = clip_limits([1.2, 1.3], log=False, include=(1.0, 2.0))
    assert lo < 1.0 and hi > 2.0


def _view(**kw: Any) -> TrajectoryView:
    base: dict[str, Any] = dict(
        tracks={
            "Reference": [[-20, 0], [0, 7], [20, 0]],
            "tour 40 (last)": [[-20, 0], [0, 6.8], [20, 0]],
        },
        nodes_assumed_m=[[0.1, 4.5]],
        nodes_true_m=[[0.9, 3.8]],
        learned_m=[[0.0, 5.2]],
        flown_m=[[0.4, 4.3]],
        loiter_radius_m=2.86,
        start_m=(-20.0, 0.0),
        end_m=(20.0, 0.0),
        title="transfer on single-node-s1: tour 40 (last)",
        node_ids=("n1",),
    )
    base.update(kw)
    return TrajectoryView(**base)


def test_trajectory_figure_shows_flown_waypoint_true_node_and_fence() -> None:
    fig = trajectory_figure(
        _view(fence_polygon_m=[[-30, -10], [30, -10], [30, 15], [-30, 15]], fence_radius_m=40.0)
    )
    assert fig.get_suptitle() == "transfer on single-node-s1: tour 40 (last)"
    ax = fig.axes[0]
    assert ax.get_xlabel() == "east of the mission origin [m]"
    assert ax.get_ylabel() == "north of the mission origin [m]"
    labels = [t.get_text() for t in fig.axes[-1].get_legend().get_texts()]
    for want in (
        "node, assumed position (mission)",
        "node, true position (world)",
        "flown waypoint (θ_w + exploration noise)",
        "commanded loiter circle",
        "geofence polygon",
        "geofence radius 40 m",
        "learned waypoint θ_w (after the last tour)",
    ):
        assert want in labels, want
    assert "tour 40 (last): flown path (3 fixes)" in labels
    # the commanded loiter circle is centred on the flown waypoint, not on θ_w
    circle = next(p for p in ax.patches if p.get_label() == "commanded loiter circle")
    assert circle.center == pytest.approx((0.4, 4.3))


def test_a_near_fence_is_framed_a_far_one_named() -> None:
    # The tour spans 40 m: a fence 2 × 50 m wide is framed, one 2 × 500 m wide is not.
    near = trajectory_figure(_view(fence_polygon_m=[[-50, -50], [50, -50], [50, 50], [-50, 50]]))
    x_lo, x_hi = near.axes[0].get_xlim()
    assert x_lo < -50 and x_hi > 50
    labels = [t.get_text() for t in near.axes[-1].get_legend().get_texts()]
    assert "geofence polygon" in labels
    far = trajectory_figure(_view(fence_radius_m=500.0))
    x_lo, x_hi = far.axes[0].get_xlim()
    assert -30 < x_lo < -20 and 20 < x_hi < 30
    labels = [t.get_text() for t in far.axes[-1].get_legend().get_texts()]
    assert "geofence radius 500 m (beyond this view)" in labels


def test_trajectory_without_a_world_draws_no_true_node_and_zooms_on_the_loiters() -> None:
    fig = trajectory_figure(_view(nodes_true_m=None))
    labels = [t.get_text() for t in fig.axes[-1].get_legend().get_texts()]
    assert "node, true position (world)" not in labels
    assert len(fig.axes) == 2 and fig.axes[1].get_title() == "zoom on the loiters"
    x0, x1 = fig.axes[1].get_xlim()
    assert x1 - x0 < 15.0  # the loiter region, not the 40 m tour


def _body(trials: int = 40, runs: int = 10) -> dict[str, Any]:
    t = np.arange(trials)
    curve = {
        "energy_log2_ratio": list(np.log2(1.0 - 0.5 * t / trials)),
        "length_log2_ratio": list(np.log2(1.0 + 0.8 * t / trials)),
        "cost_log2_ratio": list(np.log2(1.0 - 0.4 * t / trials)),
        "overrun_fraction": [0.0] * trials,
    }
    spiky = {k: list(v) for k, v in curve.items()}
    spiky["energy_log2_ratio"][5] = np.log2(500.0)
    return {
        "name": "single-node",
        "experiments": 2,
        "trials": trials,
        "runs": runs,
        "algorithms": ["pgrl", "cma-es"],
        "windows": {
            "runs": {"early": [1, 2], "late": [9, 10]},
            "trials": {"first20": [1, 8], "last21": [33, 40]},
        },
        "curves": {
            "pgrl": {"early": curve, "late": curve},
            "cma-es": {"early": spiky, "late": curve},
        },
        "per_run": {
            a: {"energy_ratio_last": [0.6] * runs, "quality": [0.0] * runs}
            for a in ("pgrl", "cma-es")
        },
        "metapolicy": {},
    }


def test_lab_curves_in_plain_ratios_from_trial_one_with_the_spike_clipped() -> None:
    fig = lab_plots.curves_figure(_body(), "energy_log2_ratio")
    ax = fig.axes[0]
    assert ax.get_yscale() == "log" and ax.get_ylabel() == "energy / Reference (log scale)"
    assert ax.get_xlabel() == "trial (from 1)"
    assert ax.get_title().startswith("single-node: energy vs trial")
    assert ax.lines[0].get_xdata()[0] == 1
    assert ax.get_ylim()[1] < 2.0  # CMA-ES's 500x did not flatten the curves
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert "cma-es, runs 1–2 (early)" in labels and "1 points beyond the axis" in labels
    assert ax.get_legend().get_window_extent().x0 >= ax.get_window_extent().x1
    length = lab_plots.curves_figure(_body(), "length_log2_ratio").axes[0]
    assert length.get_yscale() == "linear" and length.get_ylabel() == "length / Reference"


def test_lab_trajectory_and_runs_have_labels_colour_bar_and_titles() -> None:
    problem = generate_problem("single-node", rng=np.random.default_rng(5))
    x = np.linspace(-20.0, 20.0, 81)
    sample = SampleTour(
        algorithm="pgrl",
        x_m=x,
        y_m=4.0 - np.abs(x) / 5.0,
        power_w=np.where(np.abs(x) < 6.0, 75.0, 0.0),
        waypoints_m=np.array([[0.5, 4.0]]),
        assumed_m=np.array(problem.assumed_positions_m),
        world=problem.world,
    )
    fig = lab_plots.trajectories_figure((sample,), "single-node")
    ax = fig.axes[0]
    assert (ax.get_xlabel(), ax.get_ylabel()) == ("x [m]", "y [m]")
    assert ax.get_title() == "pgrl on single-node, last tour of the last run"
    bar = next(a for a in fig.axes if a is not ax)
    assert bar.get_ylabel() == "best node's rate at full power, level flight [bit/s]"
    labels = [t.get_text() for t in fig.legends[0].get_texts()]
    assert {
        "flown path",
        "transmitting (dot area ∝ power)",
        "node, true position",
        "node, assumed position",
        "flown waypoint",
    } <= set(labels)

    fig = lab_plots.runs_figure(_body())
    assert fig.axes[0].get_title() == "single-node: trained energy per run, trials 33–40 (last 8)"
    assert fig.axes[0].get_xlabel() == "run (from 1)"
    assert fig.axes[0].lines[0].get_xdata()[0] == 1


@pytest.mark.parametrize(
    ("key", "bounds", "title"),
    [
        ("early", [1, 1], "run 1 (early)"),
        ("late", [81, 100], "runs 81–100 (late)"),
        ("first20", [1, 20], "trials 1–20 (first 20)"),
        ("last21", [33, 40], "trials 33–40 (last 8)"),
        ("last21", [40, 40], "trial 40 (last 1)"),
    ],
)
def test_window_titles_fit_small_runs(key: str, bounds: list[int], title: str) -> None:
    assert window_title(key, bounds) == title
