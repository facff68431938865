"""Throughput of ``sitl_sim.core.fly_tours``: tours per second by batch size, numpy vs compiled.

Cases: single-node and five-node paper problems (docs/MODEL.md "Problems"), flown by Reference
and by a learning-mode policy with draws (P_target 1, R_T −10 dB, σ 0.2, waypoints at the nodes,
d_max = 2 × the problem's Reference length), in batches of 1, 64 and 1024 lanes, by both paths:
numpy (``FERRY_JIT=0``) and the numba kernel (``sitl_sim/core/compiled.py``, the default when
numba imports). The scalar oracle is the plain-Python tour of
``tests/unit/sitl_sim/core/core_oracle.py``.

Times are the best of the repeats, as wall clock and as this process's CPU time: the machine is
shared, and the CPU time is what the batch costs. Speed-ups are CPU vs CPU. The kernel's JIT
compile time is measured in fresh interpreters: cold (empty numba cache) and cached.

Usage: ``python benchmarks/bench_fly.py [--quick]``; writes ``benchmarks/results/bench_fly.json``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests" / "unit" / "sitl_sim" / "core"))

from core_oracle import fly_scalar  # noqa: E402
from core_problems import five_node, plan, single_node  # noqa: E402

from sitl_sim.core import fly_tours  # noqa: E402
from sitl_sim.core.batch import JIT_ENV, compiled_available  # noqa: E402

OUT = ROOT / "benchmarks" / "results" / "bench_fly.json"


def _cases(kind: str, policy: str, n: int, seed: int):
    rng = np.random.default_rng(seed)
    worlds = [(single_node if kind == "single" else five_node)(rng) for _ in range(n)]
    plans = [plan(w, "reference") for w in worlds]
    if policy == "learning":
        ref = fly_tours(worlds, plans, [np.random.default_rng(0) for _ in worlds])
        plans = [
            plan(w, "learning", d_max_m=2.0 * d) for w, d in zip(worlds, ref.length_m, strict=True)
        ]
    return worlds, plans


def _time_batch(worlds, plans, repeats: int, *, jit: bool) -> tuple[float, float, float]:
    """Best wall time, best CPU time of this process (the machine is shared) and mean steps."""
    best, best_cpu = np.inf, np.inf
    steps = 0.0
    for r in range(repeats):
        rngs = [np.random.default_rng(10_000 * r + i) for i in range(len(worlds))]
        t0, c0 = time.perf_counter(), time.process_time()
        out = fly_tours(worlds, plans, rngs, jit=jit)
        best = min(best, time.perf_counter() - t0)
        best_cpu = min(best_cpu, time.process_time() - c0)
        steps = float(out.steps.mean())
    return best, best_cpu, steps


_JIT_PROBE = """
import time, numpy as np
t0 = time.perf_counter()
from sitl_sim.core import NodeTruth, ServiceMode, TourPlan, World, fly_tours
w = World(nodes=(NodeTruth(id="n1", position_m=(0.0, 0.0), dipole=(0.0, 0.0, 1.0), req_bits=5.0),))
p = TourPlan(waypoints_m=np.zeros((1, 2)), served_node=np.array([0]), mode=ServiceMode.LEARNING,
             p_target_frac=np.ones(1), rt_db=np.zeros(1), sigma_frac=np.full(1, 0.2),
             phi_per_db=np.ones(1))
fly_tours([w], [p], [np.random.default_rng(0)], record=True)
print(time.perf_counter() - t0)
"""


def _jit_seconds(cache_dir: str | None, *, jit: bool = True) -> float:
    """Seconds to import the core and fly one recorded tour in a fresh interpreter (the JIT)."""
    env = {k: v for k, v in os.environ.items() if not k.startswith("NUMBA_") and k != JIT_ENV}
    if not jit:
        env[JIT_ENV] = "0"
    if cache_dir is not None:
        # Only the user-provided locator: an empty directory is a cold cache.
        env.update(
            NUMBA_CACHE_DIR=cache_dir, NUMBA_CACHE_LOCATOR_CLASSES="UserProvidedCacheLocator"
        )
    out = subprocess.run(
        [sys.executable, "-c", _JIT_PROBE], env=env, capture_output=True, text=True, check=True
    )
    return float(out.stdout.strip())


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
    if not compiled_available():
        raise SystemExit("bench_fly: numba is not installed (pip install '.[fast]')")
    repeats = 1 if args.quick else 3
    with tempfile.TemporaryDirectory() as tmp:
        jit = {
            "cold_s": _jit_seconds(tmp),
            "cached_s": _jit_seconds(tmp),
            "numpy_path_s": _jit_seconds(None, jit=False),
        }
    print(
        f"import + one tour in a fresh interpreter: compiled cold {jit['cold_s']:.2f} s, "
        f"cached {jit['cached_s']:.2f} s; numpy path {jit['numpy_path_s']:.2f} s"
    )
    fly_tours(*_cases("single", "learning", 1, seed=0), [np.random.default_rng(0)])  # load
    rows = []
    for kind in ("single", "five"):
        for policy in ("reference", "learning"):
            worlds, plans = _cases(kind, policy, 1024, seed=42)
            oracle_s = _time_oracle(worlds, plans, 4 if args.quick else 16)
            for lanes in (1, 64, 1024):
                row = {
                    "problem": kind,
                    "policy": policy,
                    "lanes": lanes,
                    "oracle_cpu_s_per_tour": oracle_s,
                }
                for path, on in (("numpy", False), ("compiled", True)):
                    wall_s, cpu_s, steps = _time_batch(
                        worlds[:lanes], plans[:lanes], repeats, jit=on
                    )
                    row[path] = {
                        "wall_s": wall_s,
                        "cpu_s": cpu_s,
                        "tours_per_s": lanes / wall_s,
                        "tours_per_cpu_s": lanes / cpu_s,
                        "ns_per_lane_step": cpu_s / (lanes * steps) * 1e9,
                        "speedup_vs_oracle_cpu": oracle_s * lanes / cpu_s,
                    }
                    row["mean_steps"] = steps
                row["compiled_speedup_vs_numpy_cpu"] = (
                    row["numpy"]["cpu_s"] / row["compiled"]["cpu_s"]
                )
                rows.append(row)
                print(
                    f"{kind:6} {policy:9} lanes={lanes:5d} steps={steps:6.1f}  numpy "
                    f"{row['numpy']['cpu_s']:7.4f} s ({row['numpy']['ns_per_lane_step']:5.0f} "
                    f"ns/lane-step)  compiled {row['compiled']['cpu_s']:7.4f} s "
                    f"({row['compiled']['ns_per_lane_step']:4.0f} ns/lane-step)  "
                    f"x{row['compiled_speedup_vs_numpy_cpu']:5.1f}  oracle "
                    f"{oracle_s * 1e3:5.1f} ms/tour"
                )
    os.environ.pop(JIT_ENV, None)
    OUT.parent.mkdir(parents=True, exist_ok=True)
    meta = {
        "python": platform.python_version(),
        "numpy": np.__version__,
        "numba": _numba_version(),
        "machine": platform.machine(),
        "cpus": os.cpu_count(),
        "load_avg_1m": os.getloadavg()[0],
        "jit": jit,
    }
    OUT.write_text(json.dumps({"meta": meta, "rows": rows}, indent=2) + "\n")
    print(f"wrote {OUT.relative_to(ROOT)}")


def _numba_version() -> str:
    import numba  # only for the record; the kernel itself imports it on first use

    return str(numba.__version__)


if __name__ == "__main__":
    main()
