"""Lab throughput: tours/s of ``ferry-gcs experiment single-node`` and the paper-scale projection.

Runs are sequential (the metapolicy carries across them) and so are trials, so a lab run is
R·T trial steps, each one ``fly_tours`` batch of (experiments in the job) × algorithms lanes. The
projection for paper scale (50 × 100 × 100, five algorithms, --jobs 2) is therefore
R·T × (seconds per trial step of a 25-experiment job), the two jobs running side by side on the
two cores. The target is stated for the paper's five algorithms; the CLI's ``single-node`` also
flies the lab's cma-es baseline, so that protocol is projected too (``cli_protocol``). Which
``fly_tours`` path ran (compiled with numba, or numpy) is recorded. Run:
``.venv/bin/python benchmarks/bench_experiment.py [--trials 10]``; writes
``benchmarks/results/bench_experiment.json``. The machine's load average is recorded with it,
because the numbers scale with whatever else is running.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import platform
import time
from pathlib import Path

from ferry_gcs.experiments.protocols import Protocol, protocol
from ferry_gcs.experiments.runner import run_lab
from sitl_sim.core.batch import compiled_available

PAPER = {"experiments": 50, "runs": 100, "trials": 100, "jobs": 2}
TARGET_S = 600.0


def paper_protocol() -> Protocol:
    """single-node with the paper's five algorithms (the lab's cma-es baseline is extra)."""
    spec = protocol("single-node")
    return dataclasses.replace(spec, algorithms=tuple(a for a in spec.algorithms if a != "cma-es"))


def measure(spec: Protocol, n_experiments: int, n_trials: int) -> dict[str, float]:
    """Seconds per trial step for one job of ``n_experiments`` experiments of ``spec``."""
    t0, c0 = time.perf_counter(), time.process_time()
    lab = run_lab(spec, seed=1, n_experiments=n_experiments, n_runs=1, n_trials=n_trials,
                  jobs=1, search_runs=0)  # fmt: skip
    wall_s, cpu_s = time.perf_counter() - t0, time.process_time() - c0
    tours = lab.energy_j.size
    return {"algorithms": len(spec.algorithms), "experiments": n_experiments,
            "lanes": n_experiments * len(spec.algorithms),
            "trial_steps": n_trials, "wall_s": wall_s, "cpu_s": cpu_s,
            "tours_per_s": tours / wall_s, "tours_per_cpu_s": tours / cpu_s,
            "s_per_trial_step": wall_s / n_trials,
            "cpu_s_per_trial_step": cpu_s / n_trials}  # fmt: skip


def main() -> None:
    """Measure, project, print, write the JSON."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=10)
    args = parser.parse_args()
    per_job = PAPER["experiments"] // PAPER["jobs"]
    # Load the compiled kernel (numba's cache) before timing: a lab job pays that once.
    measure(paper_protocol(), 2, 2)
    rows = [measure(paper_protocol(), n, args.trials) for n in (2, per_job)]
    cli = measure(protocol("single-node"), per_job, args.trials)
    step_s = rows[-1]["s_per_trial_step"]
    projected_s = PAPER["runs"] * PAPER["trials"] * step_s
    # On an idle machine each job would get a whole core: CPU time is the wall time then.
    projected_idle_s = PAPER["runs"] * PAPER["trials"] * rows[-1]["cpu_s_per_trial_step"]
    tours = PAPER["experiments"] * PAPER["runs"] * PAPER["trials"] * 5
    cli_projected_s = PAPER["runs"] * PAPER["trials"] * cli["s_per_trial_step"]
    out = {
        "fly_path": "compiled" if compiled_available() else "numpy",
        "rows": rows,
        "paper_scale": {
            **PAPER,
            "algorithms": 5,
            "tours": tours,
            "projected_wall_s": projected_s,
            "projected_wall_idle_s": projected_idle_s,
            "target_s": TARGET_S,
            "projected_tours_per_s": tours / projected_s,
        },
        "cli_protocol": {
            **cli,
            "projected_wall_s": cli_projected_s,
            "projected_wall_idle_s": PAPER["runs"] * PAPER["trials"] * cli["cpu_s_per_trial_step"],
        },
        "load_average": os.getloadavg(),
        "cpu_count": os.cpu_count(),
        "python": platform.python_version(),
    }
    print(f"fly_tours path: {out['fly_path']}")
    for r in [*rows, cli]:
        print(
            f"{r['algorithms']} algorithms, {r['lanes']:4d} lanes: {r['tours_per_s']:8.1f} "
            f"tours/s wall, {r['tours_per_cpu_s']:8.1f} tours/CPU-s, "
            f"{r['s_per_trial_step']:.3f} s per step"
        )
    print(
        f"paper scale (50 × 100 × 100, 5 algorithms, --jobs 2): projected {projected_s:.0f} s "
        f"wall at this load (average {out['load_average'][0]:.1f}), {projected_idle_s:.0f} s "
        f"({projected_idle_s / 60:.1f} min) with a free core per job; target "
        f"{TARGET_S / 60:.0f} min"
    )
    print(
        f"the CLI's single-node (+ cma-es, {cli['lanes']} lanes per job): projected "
        f"{cli_projected_s:.0f} s wall at this load"
    )
    path = Path(__file__).resolve().parent / "results" / "bench_experiment.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(out, indent=1) + "\n")
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
