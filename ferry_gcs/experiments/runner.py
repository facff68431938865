"""A lab run: split the experiments over jobs, run them (in-process or spawned), stack the results.

``jobs = 1`` runs in this process; ``jobs > 1`` uses a spawn-context process pool (safe on every
platform: the job spec and its records pickle, workers import only this package). Experiments are
split into contiguous groups, one per job; each group flies all its lanes in one batch per trial
step. Results depend only on the seed (``job.py``), so any ``jobs`` gives the same numbers.
"""

from __future__ import annotations

import logging
import multiprocessing as mp
import os
import queue
from collections.abc import Callable
from typing import Any

from ferry_gcs.experiments.job import JobSpec, run_job
from ferry_gcs.experiments.protocols import Protocol
from ferry_gcs.experiments.results import ExperimentRecord, LabResults, stack
from sitl_sim.core import batch

__all__ = ["NO_KERNEL_WARNING", "run_lab", "split_experiments", "warn_if_no_kernel"]

log = logging.getLogger(__name__)

_POLL_S = 0.2


def split_experiments(n_experiments: int, jobs: int) -> list[tuple[int, ...]]:
    """Contiguous, near-equal groups of experiment indices, one per job (no empty group)."""
    if n_experiments < 1 or jobs < 1:
        raise ValueError(f"need ≥ 1 experiment and ≥ 1 job, got {n_experiments}, {jobs}")
    jobs = min(jobs, n_experiments)
    base, extra = divmod(n_experiments, jobs)
    groups, start = [], 0
    for j in range(jobs):
        size = base + (1 if j < extra else 0)
        groups.append(tuple(range(start, start + size)))
        start += size
    return groups


def _worker(spec: JobSpec, progress_queue: Any) -> list[ExperimentRecord]:
    """Entry point of a spawned worker: run one job, report progress through the queue."""
    return run_job(spec, progress_queue.put)


def _run_pool(specs: list[JobSpec], progress: Callable[[int], None]) -> list[ExperimentRecord]:
    ctx = mp.get_context("spawn")
    with ctx.Manager() as manager, ctx.Pool(len(specs)) as pool:
        progress_queue = manager.Queue()
        pending = [pool.apply_async(_worker, (s, progress_queue)) for s in specs]
        while not all(p.ready() for p in pending):
            try:
                progress(progress_queue.get(timeout=_POLL_S))
            except queue.Empty:
                pass
        while not progress_queue.empty():
            progress(progress_queue.get())
        return [rec for p in pending for rec in p.get()]


_KERNEL_WARNED = False
NO_KERNEL_WARNING = (
    "numba is not installed: the lab flies its tours on the numpy path, about 50x slower at "
    "small sizes (a 2 x 10 x 100 experiment: 8 s with the compiled kernel, 398 s without). "
    "Install it with: pip install 'ferry[fast]' (in this repo: .venv/bin/pip install -e "
    "'.[fast]'); FERRY_JIT=0 chooses the numpy path on purpose and silences this."
)


def warn_if_no_kernel() -> bool:
    """Warn once per process when ``fly_tours`` has no compiled kernel (numba missing) and
    FERRY_JIT does not ask for the numpy path. Returns whether the kernel is there."""
    global _KERNEL_WARNED
    if batch.compiled_available():
        return True
    if os.environ.get(batch.JIT_ENV, "") != "0" and not _KERNEL_WARNED:
        _KERNEL_WARNED = True
        log.warning("%s", NO_KERNEL_WARNING)
    return False


def _warm_kernel() -> None:
    """Compile the kernel here, once, before the pool starts (or load it: ≈ 0.4 s idle).

    numba's on-disk cache has no lock between processes: on a cold cache (compiled.py changed,
    a fresh clone) every spawned job compiled the kernel at the same moment, each paying the
    whole JIT (docs/RESULTS.md "Speed", session 6: ≈ 36 s of CPU each at load 5–7). Compiled
    here first, the jobs load it from the cache."""
    from sitl_sim.core import compiled

    compiled.warm()


def run_lab(
    protocol: Protocol,
    *,
    seed: int,
    n_experiments: int,
    n_runs: int,
    n_trials: int,
    jobs: int = 1,
    search_runs: int = 1,
    progress: Callable[[int], None] | None = None,
) -> LabResults:
    """Run ``n_experiments`` experiments of a protocol and stack them (see ``job.py``).

    Parameters
    ----------
    protocol : Protocol
        Preset, algorithms and learner settings.
    seed : int
        Root of every stream: results depend on it alone.
    n_experiments, n_runs, n_trials : int
        E, R, T of §VI.
    jobs : int
        Worker processes (1 = in-process).
    search_runs : int
        Runs per experiment whose problem also gets the exhaustive best-policy search.
    progress : callable, optional
        Called with the number of experiment-trials completed (total E·R·T).
    """
    if n_runs < 1 or n_trials < 1:
        raise ValueError(f"need ≥ 1 run and ≥ 1 trial, got {n_runs}, {n_trials}")
    kernel = warn_if_no_kernel()
    specs = [JobSpec(protocol=protocol, seed=seed, n_experiments=n_experiments, experiments=g,
                     n_runs=n_runs, n_trials=n_trials, search_runs=search_runs)
             for g in split_experiments(n_experiments, jobs)]  # fmt: skip
    report = progress if progress is not None else (lambda n: None)
    if len(specs) == 1:
        records = run_job(specs[0], report)
    else:
        if kernel:
            _warm_kernel()
        records = _run_pool(specs, report)
    return stack(
        records,
        name=protocol.name,
        algorithms=protocol.algorithms,
        seed=seed,
        rho=protocol.config.rho,
    )
