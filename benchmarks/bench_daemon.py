"""Tours per second of ``ferry-gcs run`` over MAVLink loopback (bundled SITL, --speedup max).

Flies the single-node mission with PGRL and times the full per-tour lifecycle (param pushes with
echo, mission upload + read-back, start, follow, report, learn, fsync'd persist) between
consecutive trial completions. Then flies the very same tours (the logged flown waypoints and
power params) in-process with ``sitl_sim.core.fly_tours`` — the lab — and prints the ratio.
Target: >= 5 tours/s over MAVLink.

    .venv/bin/python benchmarks/bench_daemon.py [--trials 30] [--out benchmarks/results/bench_daemon.json]
"""

from __future__ import annotations

import argparse
import json
import math
import platform
import tempfile
import time
from pathlib import Path

import numpy as np

from ferry_gcs.config import load_mission
from ferry_gcs.daemon.records import proposal_from_dict
from ferry_gcs.daemon.session import RunOptions, run_session
from ferry_gcs.experiments.bridge import fly_plan, plan_from_proposal
from sitl_sim.worldfile import load_world

ROOT = Path(__file__).resolve().parents[1]
MISSION = ROOT / "missions" / "single_node" / "mission.yaml"
SEED = 1


def _mavlink_run(trials: int, out: Path) -> tuple[float, list[dict], float]:
    stamps: list[float] = []
    t0 = time.perf_counter()
    outcome = run_session(RunOptions(mission_path=MISSION, out=out, algorithm="pgrl",
                                     trials=trials, seed=SEED),
                          on_trial=lambda s: stamps.append(time.perf_counter()))
    total_s = time.perf_counter() - t0
    tours_per_s = (len(stamps) - 1) / (stamps[-1] - stamps[0])
    return tours_per_s, outcome.trials, total_s


def _lab_rate(trials: list[dict], d_max_m: float) -> float:
    mission = load_mission(MISSION)
    world = load_world(mission.world_path).world
    plans = [plan_from_proposal(mission, world, proposal_from_dict(t["proposal"]),
                                d_max_m=d_max_m) for t in trials]
    t0 = time.perf_counter()
    for k, plan in enumerate(plans):
        fly_plan(world, plan, rng=np.random.default_rng([SEED, k]))
    return len(plans) / (time.perf_counter() - t0)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=30)
    parser.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results" / "bench_daemon.json")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        rate, trials, total_s = _mavlink_run(args.trials, Path(tmp) / "run")
        d_max_m = json.loads((Path(tmp) / "run" / "reference.json").read_text())["d_max_m"]
    lab = _lab_rate(trials, d_max_m)
    result = {
        "trials": args.trials, "mavlink_tours_per_s": round(rate, 3),
        "lab_tours_per_s": round(lab, 3), "mavlink_over_lab": round(rate / lab, 4),
        "run_wall_s": round(total_s, 2), "target_tours_per_s": 5.0,
        "meets_target": bool(rate >= 5.0), "machine": platform.machine(),
        "python": platform.python_version(), "cpus": __import__("os").cpu_count(),
        "note": "single node, --speedup max, bundled SITL, loopback UDP; lab = same tours "
                "flown one by one with fly_tours in-process",
    }
    print(f"MAVLink loopback: {rate:.2f} tours/s (target 5); lab: {lab:.1f} tours/s; "
          f"ratio {rate / lab:.3f}; whole run {total_s:.1f} s")
    if not math.isfinite(rate):
        raise SystemExit("no rate measured")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2) + "\n")


if __name__ == "__main__":
    main()
