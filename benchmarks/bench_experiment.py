"""Lab throughput: CPU per trial step of ``ferry-gcs experiment single-node`` and paper scale.

Runs are sequential (the metapolicy carries across them) and so are trials, so a lab run is
R·T trial steps, each one ``fly_tours`` batch of (experiments in the job) × algorithms lanes. Paper
scale (50 × 100 × 100, --jobs 2) is two jobs of 25 experiments side by side, one per core; this
measures whole runs of such a job (every trial of a run: the learners' tours grow within it to
≈ 1.6–1.8× the Reference's, so a run's first trials alone project too little) and projects

    CPU = jobs × R·T × the job's CPU per trial step;  wall on an idle 2-core machine ≈ CPU / jobs.

The target is stated for the paper's five algorithms (wall ≤ 10 min: ≤ 600 s of CPU per job); the
CLI's ``single-node`` also flies the lab's cma-es baseline, so that protocol is projected too
(``cli_protocol``). docs/RESULTS.md "Speed" compares the projection with a measured paper-scale
run. ``--parts`` adds where a trial step's CPU goes (the kernel, the agents, the Python between
them), timed by wrapping those functions (≈ 1 µs per call of its own, so the parts add up to a
little more than the plain measurement). Which ``fly_tours`` path ran (compiled with numba, or
numpy) is recorded, and the load average: the numbers scale with whatever else runs (compare two
versions in one sitting, not against an old file).

Run: ``.venv/bin/python benchmarks/bench_experiment.py [--runs 1] [--trials 100] [--parts]``;
writes ``benchmarks/results/bench_experiment.json``.
"""

from __future__ import annotations

import argparse
import collections
import dataclasses
import json
import os
import platform
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from ferry_gcs.experiments import job, lanes, seeding
from ferry_gcs.experiments.protocols import Protocol, protocol
from ferry_gcs.experiments.runner import run_lab
from ferry_gcs.learning import Agent
from sitl_sim.core.batch import compiled_available

PAPER = {"experiments": 50, "runs": 100, "trials": 100, "jobs": 2}
TARGET_WALL_S = 600.0


def paper_protocol() -> Protocol:
    """single-node with the paper's five algorithms (the lab's cma-es baseline is extra)."""
    spec = protocol("single-node")
    return dataclasses.replace(spec, algorithms=tuple(a for a in spec.algorithms if a != "cma-es"))


def measure(spec: Protocol, n_experiments: int, n_runs: int, n_trials: int) -> dict[str, float]:
    """CPU and wall of one job of ``n_experiments`` experiments of ``spec`` (seed 2026)."""
    t0, c0 = time.perf_counter(), time.process_time()
    lab = run_lab(spec, seed=2026, n_experiments=n_experiments, n_runs=n_runs,
                  n_trials=n_trials, jobs=1, search_runs=0)  # fmt: skip
    wall_s, cpu_s = time.perf_counter() - t0, time.process_time() - c0
    tours = lab.energy_j.size
    steps = n_runs * n_trials
    return {"algorithms": len(spec.algorithms), "experiments": n_experiments,
            "lanes": n_experiments * len(spec.algorithms), "runs": n_runs,
            "trial_steps": steps, "wall_s": wall_s, "cpu_s": cpu_s,
            "tours_per_cpu_s": tours / cpu_s, "cpu_s_per_trial_step": cpu_s / steps}  # fmt: skip


def project(row: dict[str, float]) -> dict[str, float]:
    """Paper scale from one job's row: CPU of both jobs, and wall with a core per job."""
    per_job_s = row["cpu_s_per_trial_step"] * PAPER["runs"] * PAPER["trials"]
    return {"projected_cpu_s": PAPER["jobs"] * per_job_s, "projected_wall_idle_s": per_job_s}


_PARTS: dict[str, tuple[Any, str]] = {
    "agents: propose": (Agent, "propose"),
    "agents: learn": (Agent, "learn"),
    "agents: end_run (Θ step)": (Agent, "end_run"),
    "fly_tours (packing + kernel)": (job, "fly_tours"),
    "plans from proposals": (lanes, "plan_from_proposal"),
    "reports from the batch": (lanes, "reports"),
    "tour generators (seeding)": (seeding, "reseed"),
}


@contextmanager
def timed_parts() -> Iterator[dict[str, float]]:
    """CPU seconds spent in each of ``_PARTS`` (and the kernel) while the block runs."""
    spent: dict[str, float] = collections.defaultdict(float)
    parts = dict(_PARTS)
    if compiled_available():
        from sitl_sim.core import compiled

        parts["the compiled kernel"] = (compiled, "_fly_kernel")
    originals = {name: getattr(owner, attr) for name, (owner, attr) in parts.items()}

    def wrapped(name: str, fn: Callable[..., Any]) -> Callable[..., Any]:
        def call(*args: Any, **kwargs: Any) -> Any:
            c0 = time.process_time()
            try:
                return fn(*args, **kwargs)
            finally:
                spent[name] += time.process_time() - c0

        return call

    for name, (owner, attr) in parts.items():
        setattr(owner, attr, wrapped(name, originals[name]))
    try:
        yield spent
    finally:
        for name, (owner, attr) in parts.items():
            setattr(owner, attr, originals[name])


def main() -> None:
    """Measure, project, print, write the JSON."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=1, help="runs per measured job (1)")
    parser.add_argument("--trials", type=int, default=100, help="trials per run (100)")
    parser.add_argument("--parts", action="store_true", help="also time the parts of a step")
    args = parser.parse_args()
    per_job = PAPER["experiments"] // PAPER["jobs"]
    # Load the compiled kernel (numba's cache) before timing: a lab job pays that once.
    measure(paper_protocol(), 2, 1, 2)
    rows = [measure(paper_protocol(), n, args.runs, args.trials) for n in (2, per_job)]
    cli = measure(protocol("single-node"), per_job, args.runs, args.trials)
    paper = project(rows[-1])
    out: dict[str, Any] = {
        "fly_path": "compiled" if compiled_available() else "numpy",
        "rows": rows,
        "paper_scale": {
            **PAPER,
            "algorithms": 5,
            "tours": PAPER["experiments"] * PAPER["runs"] * PAPER["trials"] * 5,
            **paper,
            "target_wall_s": TARGET_WALL_S,
        },
        "cli_protocol": {**cli, **project(cli)},
    }
    if args.parts:
        with timed_parts() as spent:
            whole = measure(paper_protocol(), per_job, args.runs, args.trials)
        steps = whole["trial_steps"]
        out["parts_ms_per_trial_step"] = {
            "total (with the timers)": 1e3 * whole["cpu_s"] / steps,
            **{k: 1e3 * v / steps for k, v in sorted(spent.items(), key=lambda kv: -kv[1])},
        }
    out |= {"load_average": os.getloadavg(), "cpu_count": os.cpu_count(),
            "python": platform.python_version()}  # fmt: skip
    print(f"fly_tours path: {out['fly_path']}")
    for r in [*rows, cli]:
        print(
            f"{r['algorithms']} algorithms, {r['lanes']:4d} lanes, {r['runs']} × "
            f"{r['trial_steps'] // r['runs']}: {r['tours_per_cpu_s']:7.0f} tours/CPU-s, "
            f"{1e3 * r['cpu_s_per_trial_step']:5.1f} ms CPU per trial step"
        )
    print(
        f"paper scale (50 × 100 × 100, 5 algorithms, --jobs 2): projected "
        f"{paper['projected_cpu_s']:.0f} s CPU, {paper['projected_wall_idle_s']:.0f} s "
        f"({paper['projected_wall_idle_s'] / 60:.1f} min) wall with a free core per job; target "
        f"{TARGET_WALL_S / 60:.0f} min (load average now {out['load_average'][0]:.1f})"
    )
    print(
        f"the CLI's single-node (+ cma-es, {cli['lanes']} lanes per job): projected "
        f"{out['cli_protocol']['projected_cpu_s']:.0f} s CPU"
    )
    for name, ms in out.get("parts_ms_per_trial_step", {}).items():
        print(f"  {name:30s} {ms:6.1f} ms")
    path = Path(__file__).resolve().parent / "results" / "bench_experiment.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(out, indent=1) + "\n")
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
