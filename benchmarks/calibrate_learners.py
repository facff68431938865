"""Calibrate the learners (docs/MODEL.md "Learner calibration"): one lab configuration per call.

Flies a protocol's problems (the lab's own streams: seed 2026 gives the problems of
docs/RESULTS.md) with some LearnerConfig fields and the nodes' eligibility rule replaced, and
prints, per algorithm, the windows issue #3's targets are stated on: late runs (last fifth) ×
last 21 trials — energy / Reference, overrun fraction (d > d_max), length / Reference — plus the
early runs, the exploit tour flown after each late run (the learned mean policy) and the trained
metapolicy Θ (mean over experiments after the last run).

Usage::

    python benchmarks/calibrate_learners.py --experiments 10 --runs 100 --trials 100 \\
        --algorithms pgrl,pgrl-mu,autodetect [--set rt_init_db=-15] [--eligibility printed] \\
        [--radio sigmoid_noise=true] [--preset five-node] [--label NAME] [--jobs 2]

It prints, per algorithm, the late energy and overrun fraction ± their standard errors over the
experiments, the share of experiments whose learned Θ has eq. 22's P_target shape (weight > 0,
zero crossing in [0.6, 1.1]; `summary.zero_crossings`) and the exploit tours.

Each call appends one JSON line to ``benchmarks/results/calibrate_learners.jsonl``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time
from pathlib import Path
from typing import Any

import numpy as np

from ferry_gcs.experiments.protocols import Protocol
from ferry_gcs.experiments.runner import run_lab
from ferry_gcs.experiments.summary import run_windows, trial_windows, zero_crossings
from ferry_gcs.learning import LearnerConfig
from sitl_sim.core import RadioSpec

RESULTS = Path(__file__).parent / "results" / "calibrate_learners.jsonl"


def _override(text: str) -> tuple[str, Any]:
    key, sep, value = text.partition("=")
    if not sep or key not in {f.name for f in dataclasses.fields(LearnerConfig)}:
        raise argparse.ArgumentTypeError(f"expected LearnerConfig FIELD=VALUE, got {text!r}")
    return key, json.loads(value)


def _radio_override(text: str) -> tuple[str, Any]:
    key, sep, value = text.partition("=")
    fields = {f.name: f.default for f in dataclasses.fields(RadioSpec)}
    if not sep or key not in fields or key == "truncated_eligibility":
        raise argparse.ArgumentTypeError(
            f"expected RadioSpec FIELD=VALUE (truncated_eligibility: --eligibility), got {text!r}"
        )
    parsed = json.loads(value)
    if isinstance(fields[key], bool) != isinstance(parsed, bool):
        raise argparse.ArgumentTypeError(f"{key}: {value!r} is not of {key}'s type")
    return key, parsed


def _se(per_experiment: np.ndarray) -> float:
    """Standard error of the mean over experiments (0 for one experiment)."""
    n = per_experiment.size
    return float(per_experiment.std(ddof=1) / np.sqrt(n)) if n > 1 else 0.0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--preset", default="single-node", choices=("single-node", "five-node"))
    ap.add_argument("--experiments", type=int, default=10)
    ap.add_argument("--runs", type=int, default=100)
    ap.add_argument("--trials", type=int, default=100)
    ap.add_argument("--seed", type=int, default=2026)
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--algorithms", default="pgrl,pgrl-mu,autodetect")
    ap.add_argument("--set", dest="overrides", type=_override, action="append", default=[])
    ap.add_argument("--eligibility", choices=("truncated", "printed"), default="truncated")
    ap.add_argument("--radio", dest="radio", type=_radio_override, action="append", default=[])
    ap.add_argument("--label", default="")
    ap.add_argument("--json", type=Path, default=RESULTS)
    args = ap.parse_args()

    algorithms = ("reference", *[a for a in args.algorithms.split(",") if a != "reference"])
    config = LearnerConfig(**dict(args.overrides))
    radio = RadioSpec(truncated_eligibility=args.eligibility == "truncated", **dict(args.radio))
    proto = Protocol(
        name="calibration",
        figure="-",
        preset=args.preset,
        algorithms=algorithms,
        config=config,
        default_trials=args.trials,
        radio=radio,
    )
    t0 = time.perf_counter()
    lab = run_lab(
        proto,
        seed=args.seed,
        n_experiments=args.experiments,
        n_runs=args.runs,
        n_trials=args.trials,
        jobs=args.jobs,
        search_runs=0,
    )
    wall_s = time.perf_counter() - t0
    runs, trials = run_windows(args.runs), trial_windows(args.trials)
    late, early = runs["late"].index, runs["early"].index
    last, first = trials["last21"].index, trials["first20"].index
    out: dict[str, Any] = {
        "label": args.label, "preset": args.preset, "experiments": args.experiments,
        "runs": args.runs, "trials": args.trials, "seed": args.seed,
        "eligibility": args.eligibility, "radio": dict(args.radio),
        "overrides": dict(args.overrides),
        "wall_s": round(wall_s, 1), "algorithms": {}}  # fmt: skip
    for a, name in enumerate(algorithms[1:], start=1):

        def window(rs: slice, a: int = a, ts: slice = last) -> dict[str, float]:
            sel = (slice(None), a, rs, ts)
            energy = lab.energy_ratio[sel].mean(axis=(1, 2))
            overrun = lab.overrun[sel].astype(np.float64).mean(axis=(1, 2))
            return {
                "energy_ratio": round(float(lab.energy_ratio[sel].mean()), 3),
                "energy_se": round(_se(energy), 3),
                "overrun_fraction": round(float(lab.overrun[sel].mean()), 3),
                "overrun_se": round(_se(overrun), 3),
                "length_ratio": round(float(lab.length_ratio[sel].mean()), 3),
            }

        sel_x = (slice(None), a, late)
        out["algorithms"][name] = {
            "late_last21": window(late),
            "early_last21": window(early),
            "early_first20": window(early, ts=first),
            "exploit_late": {
                "energy_ratio": round(float(lab.exploit_energy_ratio[sel_x].mean()), 3),
                "length_ratio": round(float(lab.exploit_length_ratio[sel_x].mean()), 3),
                "overruns": int(lab.exploit_overrun[sel_x].sum()),
                "tours": int(lab.exploit_overrun[sel_x].size),
            },
            "theta_meta_after_last_run": np.round(
                lab.theta_meta[:, a, -1].mean(axis=0), 2
            ).tolist(),
            "p_target_shape": zero_crossings(lab.theta_meta[:, a, -1])["p_target_shape"],
        }
        w, x = (out["algorithms"][name][k] for k in ("late_last21", "exploit_late"))
        e, e20 = (out["algorithms"][name][k] for k in ("early_last21", "early_first20"))
        shape = out["algorithms"][name]["p_target_shape"]
        print(
            f"{name:>11}: late runs, last 21 trials: energy {w['energy_ratio']:.3f}"
            f"±{w['energy_se']:.3f}, overrun {w['overrun_fraction']:.3f}±{w['overrun_se']:.3f}, "
            f"length {w['length_ratio']:.2f}; early runs {e['energy_ratio']:.3f} / "
            f"{e['overrun_fraction']:.3f} (first 20 trials {e20['energy_ratio']:.3f}); Θ shape "
            f"{round(shape * args.experiments)} of {args.experiments}; exploit after each late "
            f"run: energy {x['energy_ratio']:.3f}, "
            f"length {x['length_ratio']:.2f}, {x['overruns']} of {x['tours']} over d_max"
        )
    print(f"wall {wall_s:.1f} s")
    args.json.parent.mkdir(parents=True, exist_ok=True)
    with args.json.open("a") as f:
        f.write(json.dumps(out) + "\n")


if __name__ == "__main__":
    main()
