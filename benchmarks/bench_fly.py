"""Throughput of ``sitl_sim.core.fly_tours``: tours per second by batch size, and vs the oracle.

Cases: single-node and five-node paper problems (MODEL.md "Problems"), flown by Reference and by
a learning-mode policy with draws (P_target 1, R_T −10 dB, σ 0.2, waypoints at the nodes,
d_max = 2 × the problem's Reference length), in batches of 1, 64 and 1024 lanes. The scalar
oracle is the plain-Python tour of ``tests/unit/sitl_sim/core/core_oracle.py``.

Times are the best of the repeats, as wall clock and as this process's CPU time: the machine is
shared, and the CPU time is what the batch costs. Speed-ups are CPU vs CPU.

Usage: ``python benchmarks/bench_fly.py [--quick]``; writes ``benchmarks/results/bench_fly.json``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests" / "unit" / "sitl_sim" / "core"))

from core_oracle import fly_scalar  # noqa: E402
from core_problems import five_node, plan, single_node  # noqa: E402

from sitl_sim.core import fly_tours  # noqa: E402

OUT = ROOT / "benchmarks" / "results" / "bench_fly.json"


def _cases(kind: str, policy: str, n: int, seed: int):
    rng = np.random.default_rng(seed)
    worlds = [(single_node if kind == "single" else five_node)(rng) for _ in range(n)]
    plans = [plan(w, "reference") for w in worlds]
    if policy == "learning":
        ref = fly_tours(worlds, plans, [np.random.default_rng(0) for _ in worlds])
        plans = [plan(w, "learning", d_max_m=2.0 * d) for w, d in
                 zip(worlds, ref.length_m, strict=True)]
    return worlds, plans


def _time_batch(worlds, plans, repeats: int) -> tuple[float, float, float]:
    """Best wall time, best CPU time of this process (the machine is shared) and mean steps."""
    best, best_cpu = np.inf, np.inf
    steps = 0.0
    for r in range(repeats):
        rngs = [np.random.default_rng(10_000 * r + i) for i in range(len(worlds))]
        t0, c0 = time.perf_counter(), time.process_time()
        out = fly_tours(worlds, plans, rngs)
        best = min(best, time.perf_counter() - t0)
        best_cpu = min(best_cpu, time.process_time() - c0)
        steps = float(out.steps.mean())
    return best, best_cpu, steps


def _time_oracle(worlds, plans, n: int) -> float:
    """CPU seconds per tour of the scalar oracle."""
    c0 = time.process_time()
    for i in range(n):
        fly_scalar(worlds[i], plans[i], np.random.default_rng(i))
    return (time.process_time() - c0) / n


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="one repeat, fewer oracle tours")
    args = ap.parse_args()
    repeats = 1 if args.quick else 3
    rows = []
    for kind in ("single", "five"):
        for policy in ("reference", "learning"):
            worlds, plans = _cases(kind, policy, 1024, seed=42)
            oracle_s = _time_oracle(worlds, plans, 4 if args.quick else 16)
            for lanes in (1, 64, 1024):
                wall_s, cpu_s, steps = _time_batch(worlds[:lanes], plans[:lanes], repeats)
                row = {"problem": kind, "policy": policy, "lanes": lanes, "wall_s": wall_s,
                       "cpu_s": cpu_s, "tours_per_s": lanes / wall_s,
                       "tours_per_cpu_s": lanes / cpu_s, "mean_steps": steps,
                       "oracle_cpu_s_per_tour": oracle_s,
                       "speedup_vs_oracle_cpu": oracle_s * lanes / cpu_s}
                rows.append(row)
                print(f"{kind:6} {policy:9} lanes={lanes:5d}  wall {wall_s:7.3f} s  "
                      f"cpu {cpu_s:7.3f} s  {row['tours_per_cpu_s']:8.0f} tours/cpu-s  "
                      f"steps={steps:6.1f}  oracle {oracle_s * 1e3:5.1f} ms/tour  "
                      f"speed-up x{row['speedup_vs_oracle_cpu']:.1f}")
    OUT.parent.mkdir(parents=True, exist_ok=True)
    meta = {"python": platform.python_version(), "numpy": np.__version__,
            "machine": platform.machine(), "cpus": os.cpu_count(),
            "load_avg_1m": os.getloadavg()[0]}
    OUT.write_text(json.dumps({"meta": meta, "rows": rows}, indent=2) + "\n")
    print(f"wrote {OUT.relative_to(ROOT)}")


if __name__ == "__main__":
    main()
