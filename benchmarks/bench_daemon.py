"""Tours per second of ``ferry-gcs run`` over MAVLink loopback (bundled SITL, --speedup max).

Flies the single-node mission with PGRL and times the full per-tour lifecycle (param pushes with
echo, mission upload + read-back, start, follow, report, learn, fsync'd persist) between
consecutive trial completions. Then flies the very same tours (the logged flown waypoints and
power params) in-process with ``sitl_sim.core.fly_tours`` — the lab — and prints the ratio.
Target: >= 5 tours/s over MAVLink. Also records the mean wall time of each phase of a tour
(hold, node and radio params, upload + read-back, start, follow, report, append, checkpoint),
timed around the ``VehicleClient`` / ``RunStore`` calls, and the machine's load average (2
shared cores: figures move with the other users' load).

    .venv/bin/python benchmarks/bench_daemon.py [--trials 30] \
        [--out benchmarks/results/bench_daemon.json]
"""

from __future__ import annotations

import argparse
import collections
import functools
import json
import math
import os
import platform
import tempfile
import time
from pathlib import Path

import numpy as np

from ferry_gcs.config import load_mission
from ferry_gcs.daemon.records import TrialRecord
from ferry_gcs.daemon.session import RunOptions, run_session
from ferry_gcs.daemon.store import RunStore
from ferry_gcs.experiments.bridge import fly_plan, plan_from_proposal
from ferry_gcs.mavlink.vehicle import VehicleClient
from sitl_sim.worldfile import load_world

ROOT = Path(__file__).resolve().parents[1]
MISSION = ROOT / "missions" / "single_node" / "mission.yaml"
SEED = 1
_LAB_PASSES = 3
"""The lab rate is the best of this many passes (shared machine): a ratio that errs low."""


_PHASES = {
    VehicleClient: (
        "hold",
        "push_node_params",
        "push_radio_params",
        "upload_mission",
        "start_tour",
        "follow_tour",
        "fetch_report",
    ),
    RunStore: ("append_trial", "write_checkpoint"),
}


def _timed_phases() -> dict[str, list[float]]:
    """Wrap each phase method so that every call's wall time is recorded (bench only)."""
    spent: dict[str, list[float]] = collections.defaultdict(list)
    for cls, names in _PHASES.items():
        for name in (n for n in names if hasattr(cls, n)):  # an older GCS has no hold()

            def timed(*args, _f=getattr(cls, name), _name=name, **kwargs):  # noqa: B008 (bind now)
                t0 = time.perf_counter()
                try:
                    return _f(*args, **kwargs)
                finally:
                    spent[_name].append(time.perf_counter() - t0)

            setattr(cls, name, functools.wraps(getattr(cls, name))(timed))
    return spent


def _mavlink_run(trials: int, out: Path) -> tuple[float, list[dict], float]:
    stamps: list[float] = []
    t0 = time.perf_counter()
    outcome = run_session(
        RunOptions(mission_path=MISSION, out=out, algorithm="pgrl", trials=trials, seed=SEED),
        on_trial=lambda s: stamps.append(time.perf_counter()),
    )
    total_s = time.perf_counter() - t0
    tours_per_s = (len(stamps) - 1) / (stamps[-1] - stamps[0])
    return tours_per_s, outcome.trials, total_s


def _lab_rate(trials: list[TrialRecord], d_max_m: float) -> float:
    mission = load_mission(MISSION)
    world = load_world(mission.world_path).world
    plans = [plan_from_proposal(mission, world, t.proposal, d_max_m=d_max_m) for t in trials]
    best_s = math.inf
    for _ in range(_LAB_PASSES):
        t0 = time.perf_counter()
        for k, plan in enumerate(plans):
            fly_plan(world, plan, rng=np.random.default_rng([SEED, k]))
        best_s = min(best_s, time.perf_counter() - t0)
    return len(plans) / best_s


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=30)
    parser.add_argument(
        "--out", type=Path, default=ROOT / "benchmarks" / "results" / "bench_daemon.json"
    )
    parser.add_argument(
        "--before",
        type=Path,
        default=None,
        help="an earlier result JSON of this bench to keep in the output under "
        "'before' (e.g. the same bench run on an older commit just before)",
    )
    parser.add_argument(
        "--before-label", default="", help="what --before measured (commit, conditions)"
    )
    args = parser.parse_args()
    spent = _timed_phases()
    with tempfile.TemporaryDirectory() as tmp:
        rate, trials, total_s = _mavlink_run(args.trials, Path(tmp) / "run")
        d_max_m = json.loads((Path(tmp) / "run" / "reference.json").read_text())["d_max_m"]
    lab = _lab_rate(trials, d_max_m)
    result = {
        "trials": args.trials,
        "mavlink_tours_per_s": round(rate, 3),
        "lab_tours_per_s": round(lab, 3),
        "mavlink_over_lab": round(rate / lab, 4),
        "run_wall_s": round(total_s, 2),
        "target_tours_per_s": 5.0,
        "meets_target": bool(rate >= 5.0),
        "machine": platform.machine(),
        "python": platform.python_version(),
        "cpus": os.cpu_count(),
        "load_avg_1min": round(os.getloadavg()[0], 2),
        "phase_mean_ms": {k: round(1e3 * sum(v) / len(v), 2) for k, v in spent.items()},
        "upload_mission_includes": "the read-back (download + compare)",
        "note": "single node, --speedup max, bundled SITL, loopback UDP; lab = same tours "
        f"flown one by one with fly_tours in-process, best of {_LAB_PASSES} passes",
    }
    print(
        f"MAVLink loopback: {rate:.2f} tours/s (target 5); lab: {lab:.1f} tours/s; "
        f"ratio {rate / lab:.3f}; whole run {total_s:.1f} s; "
        f"load {result['load_avg_1min']}"
    )
    print("  per tour [ms]: " + ", ".join(f"{k} {v}" for k, v in result["phase_mean_ms"].items()))
    if not math.isfinite(rate):
        raise SystemExit("no rate measured")
    if args.before is not None:
        result["before"] = {
            "label": args.before_label,
            **json.loads(args.before.read_text(encoding="utf-8")),
        }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2) + "\n")


if __name__ == "__main__":
    main()
