"""Lab runs on a Dask distributed cluster: the ``--jobs`` work units, shipped as Dask tasks.

``run_on_cluster(address, tasks, fn)`` maps ``fn`` over ``tasks`` on a cluster and returns the
results in task order. ``run_lab_on_cluster`` is ``runner.run_lab`` with the job specs sent there
instead of to a local process pool: it builds the same ``JobSpec``s and maps the same
``job.run_job``, and since every number depends only on the seed and the experiment index
(``job.py``), a cluster run equals a local run of the same seed bit for bit.

Addresses: ``local:N`` starts a ``LocalCluster`` of N single-threaded worker processes on
127.0.0.1 with the dashboard off, for this call only (closed in a ``finally``); anything else is
handed to ``dask.distributed.Client`` as a scheduler address (``tcp://host:8786``). Workers of a
remote cluster need this project installed at the same version (they import ``ferry_gcs`` to
unpickle the job specs).
"""

from __future__ import annotations

import re
import warnings
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from typing import Any, TypeVar

from dask.distributed import Client, LocalCluster, as_completed

from ferry_gcs.errors import ConfigError
from ferry_gcs.experiments.job import JobSpec, run_job
from ferry_gcs.experiments.protocols import Protocol
from ferry_gcs.experiments.results import ExperimentRecord, LabResults, stack
from ferry_gcs.experiments.runner import split_experiments

__all__ = [
    "LOCAL_PREFIX",
    "local_cluster",
    "local_workers",
    "run_lab_on_cluster",
    "run_on_cluster",
]

LOCAL_PREFIX = "local:"
_CONNECT_TIMEOUT_S = 30
_SCHEDULER = re.compile(r"(tcp|tls)://[A-Za-z0-9_.\-\[\]:]+:\d{1,5}")
"""A dask scheduler address as ``Client`` takes it."""

T = TypeVar("T")
R = TypeVar("R")


def local_workers(address: str) -> int | None:
    """N of ``local:N`` (raises ``ConfigError`` unless N ≥ 1); None for a scheduler address."""
    if not address.startswith(LOCAL_PREFIX):
        if not address.strip():
            raise ConfigError("--cluster: empty address; give local:N or tcp://HOST:PORT")
        if _SCHEDULER.fullmatch(address) is None:
            raise ConfigError(
                f"--cluster: {address!r}: expected local:N (N workers here) or a "
                "scheduler address tcp://HOST:PORT (or tls://HOST:PORT)"
            )
        return None
    text = address[len(LOCAL_PREFIX) :]
    if not text.isdigit() or int(text) < 1:
        raise ConfigError(f"--cluster: {address!r}: expected local:N with N ≥ 1 workers")
    return int(text)


def local_cluster(n_workers: int) -> LocalCluster:
    """A LocalCluster of ``n_workers`` single-threaded processes on 127.0.0.1, no dashboard.

    The scheduler still serves its small HTTP endpoint (health, metrics) on 127.0.0.1; its
    "port 8787 is already in use" warning (it then takes a free port) is silenced.
    """
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="Port .* is already in use", category=UserWarning)
        return LocalCluster(n_workers=n_workers, threads_per_worker=1, processes=True,
                            host="127.0.0.1", dashboard_address=None)  # fmt: skip


@contextmanager
def _client(address: str) -> Iterator[Client]:
    """A client of the cluster at ``address``; a ``local:N`` cluster lives only as long."""
    n = local_workers(address)
    cluster = None
    client = None
    try:
        if n is None:
            try:
                client = Client(address, timeout=_CONNECT_TIMEOUT_S)
            except (OSError, TimeoutError) as exc:
                raise ConfigError(
                    f"--cluster: {address!r}: no scheduler answered within "
                    f"{_CONNECT_TIMEOUT_S} s ({type(exc).__name__})"
                ) from None
        else:
            cluster = local_cluster(n)
            client = Client(cluster, timeout=_CONNECT_TIMEOUT_S)
        yield client
    finally:
        if client is not None:
            client.close()
        if cluster is not None:
            cluster.close()


def run_on_cluster(
    address: str,
    tasks: Sequence[T],
    fn: Callable[[T], R],
    *,
    on_done: Callable[[T], None] | None = None,
) -> list[R]:
    """``[fn(t) for t in tasks]``, each call a task on the cluster at ``address``.

    Parameters
    ----------
    address : str
        ``local:N`` (a fresh LocalCluster of N processes on 127.0.0.1) or a scheduler address.
    tasks : sequence
        Picklable arguments; ``fn`` must be importable by the workers (a module-level function).
    fn : callable
        The work of one task (for the lab: ``job.run_job`` on a ``JobSpec``).
    on_done : callable, optional
        Called with each task as its result arrives (in completion order), e.g. for progress.

    Returns
    -------
    list
        The results in the order of ``tasks`` (not of completion). A task's exception is
        re-raised here.
    """
    if not tasks:
        return []
    with _client(address) as client:
        # pure=False: two equal tasks are still two runs (Dask would otherwise merge them by hash).
        futures = client.map(fn, list(tasks), pure=False)
        index = {f.key: i for i, f in enumerate(futures)}
        for future in as_completed(futures):
            if future.status == "error":
                future.result()  # re-raises the worker's exception
            if on_done is not None:
                on_done(tasks[index[future.key]])
        return list(client.gather(futures))


def _run_spec(spec: JobSpec) -> list[ExperimentRecord]:
    """One task: ``run_job`` without a progress callback (progress comes per finished task)."""
    return run_job(spec)


def run_lab_on_cluster(
    protocol: Protocol,
    *,
    address: str,
    seed: int,
    n_experiments: int,
    n_runs: int,
    n_trials: int,
    search_runs: int = 1,
    tasks: int | None = None,
    progress: Callable[[int], None] | None = None,
) -> LabResults:
    """``runner.run_lab`` on a Dask cluster; the same numbers as a local run of the same seed.

    Parameters
    ----------
    protocol, seed, n_experiments, n_runs, n_trials, search_runs
        As ``runner.run_lab``.
    address : str
        ``local:N`` or a scheduler address (see module docstring).
    tasks : int, optional
        Tasks to split the experiments into (contiguous groups, each flown in lock-step);
        default N for ``local:N`` and one task per experiment for a scheduler address.
    progress : callable, optional
        Called with the experiment-trials of each task as it finishes (total E·R·T).
    """
    if n_runs < 1 or n_trials < 1:
        raise ValueError(f"need ≥ 1 run and ≥ 1 trial, got {n_runs}, {n_trials}")
    n_tasks = tasks if tasks is not None else (local_workers(address) or n_experiments)
    specs = [JobSpec(protocol=protocol, seed=seed, n_experiments=n_experiments, experiments=g,
                     n_runs=n_runs, n_trials=n_trials, search_runs=search_runs)
             for g in split_experiments(n_experiments, n_tasks)]  # fmt: skip

    def done(spec: JobSpec) -> None:
        if progress is not None:
            progress(len(spec.experiments) * n_runs * n_trials)

    results: list[Any] = run_on_cluster(address, specs, _run_spec, on_done=done)
    records = [rec for group in results for rec in group]
    return stack(records, name=protocol.name, algorithms=protocol.algorithms, seed=seed)
