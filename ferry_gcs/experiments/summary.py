"""From stacked lab arrays to the numbers of results.json: windows, ratios, curves, bounds.

Windows (§VI): runs "early"/"late" = the first and last fifth of the runs (at least one run; the
paper's runs 1–20 and 80–100 at 100 runs); trials "first20"/"last21" = the first 20 and last 21
trials of each run when a run has at least 41 trials, else the first and last fifth (≥ 1 trial),
so short smoke runs still have two disjoint windows. Ratios are means over the experiments and the
runs/trials in the window of each trial's value over the Reference tour's on the same problem.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ferry_gcs.experiments.protocols import split_variant
from ferry_gcs.experiments.results import LabResults
from ferry_gcs.learning.types import FloatArray

__all__ = [
    "META_ALGORITHMS",
    "Window",
    "has_metapolicy",
    "metapolicy_action",
    "run_windows",
    "summarise",
    "trial_windows",
    "window_title",
    "zero_crossings",
]

META_ALGORITHMS = ("pgrl-mu", "autodetect", "transfer")
"""The algorithms with a metapolicy Θ; a variant lane (``ALGO/paper``, ``ALGO/plain``) has one
when its base algorithm does (`has_metapolicy`)."""
_DIST_RATIOS = tuple(float(x) for x in np.round(np.linspace(0.0, 2.0, 41), 6))


@dataclass(frozen=True, slots=True)
class Window:
    """A half-open index range [start, stop) with its 1-based label."""

    start: int
    stop: int

    @property
    def index(self) -> slice:
        """The window as a slice."""
        return slice(self.start, self.stop)

    def label(self) -> list[int]:
        """[first, last] as 1-based inclusive numbers (how the paper names them)."""
        return [self.start + 1, self.stop]


def run_windows(n_runs: int) -> dict[str, Window]:
    """'early' and 'late': the first and last fifth of ``n_runs`` (at least one run each)."""
    if n_runs < 1:
        raise ValueError(f"need at least one run, got {n_runs}")
    k = max(1, n_runs // 5)
    return {"early": Window(0, k), "late": Window(n_runs - k, n_runs)}


def trial_windows(n_trials: int) -> dict[str, Window]:
    """'first20' and 'last21': trials 1–20 and the last 21, or fifths when a run has < 41."""
    if n_trials < 1:
        raise ValueError(f"need at least one trial, got {n_trials}")
    if n_trials >= 41:
        first, last = 20, 21
    else:
        first = last = max(1, n_trials // 5)
    return {"first20": Window(0, first), "last21": Window(n_trials - last, n_trials)}


_WINDOW_NAMES = {
    "early": ("run", "early"),
    "late": ("run", "late"),
    "first20": ("trial", "first"),
    "last21": ("trial", "last"),
}


def window_title(key: str, bounds: Sequence[int]) -> str:
    """A window as a reader names it: "runs 1–20 (early)", "run 1 (early)", "trials 33–40
    (last 8)", from its results.json key and its 1-based [first, last]."""
    noun, where = _WINDOW_NAMES[key]
    first, last = int(bounds[0]), int(bounds[1])
    span = f"{noun} {first}" if first == last else f"{noun}s {first}–{last}"
    return f"{span} ({where})" if noun == "run" else f"{span} ({where} {last - first + 1})"


def metapolicy_action(theta_meta: FloatArray, dist_ratio: FloatArray) -> FloatArray:
    """Mean metapolicy action tanh(Θ_1·s_μ + Θ_2) per base parameter, eq. (17) (Fig. 4 middle).

    Parameters
    ----------
    theta_meta : ndarray, shape (..., 2, 2)
        Θ: row 0 weights, row 1 biases; columns P_target, R_T.
    dist_ratio : ndarray, shape (S,)
        States s_μ = d/d_max [-].

    Returns
    -------
    ndarray, shape (..., S, 2)
        Mean action direction per state for [P_target, R_T] [-].
    """
    s = np.asarray(dist_ratio, dtype=np.float64)[:, None]
    w, b = theta_meta[..., 0:1, :], theta_meta[..., 1:2, :]
    return np.tanh(w * s + b)


def _window_means(lab: LabResults, a: int, runs: Window, trials: Window) -> dict[str, float]:
    sel = (slice(None), a, runs.index, trials.index)
    return {
        "energy_ratio": float(lab.energy_ratio[sel].mean()),
        "length_ratio": float(lab.length_ratio[sel].mean()),
        "overrun_fraction": float(lab.overrun[sel].mean()),
    }


def _log2_list(x: FloatArray) -> list[float]:
    return [float(v) for v in np.log2(x)]


def _curves(lab: LabResults, a: int, runs: dict[str, Window]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, w in runs.items():
        out[key] = {
            "energy_log2_ratio": _log2_list(lab.energy_ratio[:, a, w.index].mean(axis=(0, 1))),
            "length_log2_ratio": _log2_list(lab.length_ratio[:, a, w.index].mean(axis=(0, 1))),
            "cost_log2_ratio": _log2_list(lab.cost_ratio[:, a, w.index].mean(axis=(0, 1))),
            "overrun_fraction": [float(v) for v in lab.overrun[:, a, w.index].mean(axis=(0, 1))],
        }
    return out


def _per_run(lab: LabResults, a: int, last: Window) -> dict[str, list[float]]:
    def mean_runs(x: FloatArray) -> list[float]:
        return [float(v) for v in x[:, a, :, last.index].mean(axis=(0, 2))]

    return {
        "energy_ratio_last": mean_runs(lab.energy_ratio),
        "length_ratio_last": mean_runs(lab.length_ratio),
        "overrun_fraction_last": mean_runs(lab.overrun.astype(np.float64)),
        "quality": [float(v) for v in lab.quality[:, a].mean(axis=0)],
        "shannon_efficiency": [float(v) for v in lab.shannon_efficiency[:, a].mean(axis=0)],
        "exploit_energy_ratio": [float(v) for v in lab.exploit_energy_ratio[:, a].mean(axis=0)],
        "exploit_overrun_fraction": [float(v) for v in lab.exploit_overrun[:, a].mean(axis=0)],
    }


def _exploit(lab: LabResults, a: int, runs: dict[str, Window]) -> dict[str, Any]:
    """The learned mean policy flown after each run (``job._fly_exploit``), per run window."""
    out: dict[str, Any] = {}
    for key, w in runs.items():
        sel = (slice(None), a, w.index)
        out[key] = {
            "energy_ratio": float(lab.exploit_energy_ratio[sel].mean()),
            "length_ratio": float(lab.exploit_length_ratio[sel].mean()),
            "overrun_fraction": float(lab.exploit_overrun[sel].mean()),
            "overruns": int(lab.exploit_overrun[sel].sum()),
            "tours": int(lab.exploit_overrun[sel].size),
        }
    return out


def _spread(
    lab: LabResults, a: int, runs: dict[str, Window], trials: dict[str, Window]
) -> dict[str, Any]:
    """Per-experiment means in the late runs × last trials: their std, min and max over the
    experiments (the problem-to-problem spread the paper's error bars show)."""
    sel = (slice(None), a, runs["late"].index, trials["last21"].index)
    out: dict[str, Any] = {}
    for key, x in (
        ("energy_ratio", lab.energy_ratio[sel]),
        ("overrun_fraction", lab.overrun[sel].astype(np.float64)),
    ):
        per_exp = x.mean(axis=(1, 2))
        out[key] = {
            "std": float(per_exp.std()),
            "min": float(per_exp.min()),
            "max": float(per_exp.max()),
            "per_experiment": [float(v) for v in per_exp],
        }
    return out


def zero_crossings(theta_meta: FloatArray) -> dict[str, Any]:
    """Where each learned metapolicy's mean action changes sign, per experiment.

    ΔP_target = tanh(w·s + b) crosses 0 at s = −b/w (eq. 22: 0.947, raising P_target past
    it); ``p_target_shape`` = the share of experiments with w > 0 and a crossing in
    [0.6, 1.1] (issue #12's target for eq. 22's shape).

    Parameters
    ----------
    theta_meta : ndarray, shape (E, 2, 2)
        Θ of every experiment (row 0 weights, row 1 biases; columns P_target, R_T).
    """
    w, b = theta_meta[:, 0, :], theta_meta[:, 1, :]
    with np.errstate(divide="ignore", invalid="ignore"):
        cross = np.where(w != 0.0, -b / w, np.nan)
    shape = (w[:, 0] > 0.0) & (cross[:, 0] >= 0.6) & (cross[:, 0] <= 1.1)
    return {
        "p_target_weight": [float(v) for v in w[:, 0]],
        "p_target_crossing": [float(v) for v in cross[:, 0]],
        "rt_crossing": [float(v) for v in cross[:, 1]],
        "p_target_shape": float(shape.mean()),
        "p_target_crossing_median": float(np.nanmedian(cross[:, 0]))
        if np.isfinite(cross[:, 0]).any()
        else math.nan,
    }


def has_metapolicy(lane: str) -> bool:
    """Whether the lane ``lane`` (an algorithm, or ``ALGO/VARIANT``) learns a metapolicy Θ."""
    return split_variant(lane)[0] in META_ALGORITHMS


def _metapolicy(lab: LabResults, a: int) -> dict[str, Any]:
    """Mean action vs dist ratio after an early run (8, as the paper) and after the last run."""
    n_runs = lab.theta_meta.shape[2]
    shown = sorted({min(8, n_runs), n_runs})
    actions = metapolicy_action(lab.theta_meta[:, a], np.array(_DIST_RATIOS)).mean(axis=0)
    return {
        "zero_crossings": zero_crossings(lab.theta_meta[:, a, -1]),
        "dist_ratio": list(_DIST_RATIOS),
        "runs": shown,
        "mean_action": {str(r): [[float(v) for v in row] for row in actions[r - 1]] for r in shown},
        "theta_meta_mean": {
            str(r): lab.theta_meta[:, a, r - 1].mean(axis=0).tolist() for r in shown
        },
    }


def _bounds(lab: LabResults) -> dict[str, float]:
    ref = lab.reference_energy_j
    searched = np.isfinite(lab.best_policy_j)
    best = (lab.best_policy_j[searched] / ref[searched]) if searched.any() else np.array([])
    best_len = lab.best_policy_length_m[searched] / lab.reference_length_m[searched]
    nan = math.nan
    return {
        "per_bit_ratio": float((lab.per_bit_bound_j / ref).mean()),
        "flight_time_ratio": float((lab.flight_time_bound_j / ref).mean()),
        "oracle_on_reference_ratio": float((lab.oracle_reference_j / ref).mean()),
        "best_policy_ratio": float(best.mean()) if best.size else nan,
        "best_policy_length_ratio": float(best_len.mean()) if best.size else nan,
        "best_policy_problems": int(searched.sum()),
        "reference_energy_j": float(ref.mean()),
        "reference_length_m": float(lab.reference_length_m.mean()),
    }


def summarise(lab: LabResults) -> dict[str, Any]:
    """The JSON-able body of results.json (see the module docstring for the windows)."""
    n_runs = lab.energy_j.shape[2]
    runs, trials = run_windows(n_runs), trial_windows(lab.n_trials)
    bounds = _bounds(lab)
    summary: dict[str, Any] = {}
    shannon: dict[str, Any] = {}
    cost: dict[str, Any] = {}
    gaps: dict[str, float] = {}
    best = bounds["best_policy_ratio"]
    for a, algo in enumerate(lab.algorithms):
        summary[algo] = {
            rk: {tk: _window_means(lab, a, rw, tw) for tk, tw in trials.items()}
            for rk, rw in runs.items()
        }
        shannon[algo] = {
            rk: float(lab.shannon_efficiency[:, a, rw.index].mean()) for rk, rw in runs.items()
        }
        cost[algo] = {
            rk: {
                tk: float(lab.cost_ratio[:, a, rw.index, tw.index].mean())
                for tk, tw in trials.items()
            }
            for rk, rw in runs.items()
        }
        late = summary[algo]["late"]["last21"]["energy_ratio"]
        gaps[algo] = late / best if math.isfinite(best) and best > 0 else math.nan
    return {
        "name": lab.name,
        "seed": lab.seed,
        "experiments": int(lab.energy_j.shape[0]),
        "runs": n_runs,
        "trials": lab.n_trials,
        "algorithms": list(lab.algorithms),
        "windows": {
            "runs": {k: w.label() for k, w in runs.items()},
            "trials": {k: w.label() for k, w in trials.items()},
        },
        "summary": summary,
        "shannon_efficiency": shannon,
        "cost_ratio": cost,
        "bounds": bounds,
        "gap_to_best_policy": gaps,
        "curves": {algo: _curves(lab, a, runs) for a, algo in enumerate(lab.algorithms)},
        "per_run": {
            algo: _per_run(lab, a, trials["last21"]) for a, algo in enumerate(lab.algorithms)
        },
        "exploit": {algo: _exploit(lab, a, runs) for a, algo in enumerate(lab.algorithms)},
        "spread": {algo: _spread(lab, a, runs, trials) for a, algo in enumerate(lab.algorithms)},
        "metapolicy": {
            algo: _metapolicy(lab, a)
            for a, algo in enumerate(lab.algorithms)
            if has_metapolicy(algo)
        },
    }
