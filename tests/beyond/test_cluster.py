"""Lab runs on Dask: address parsing, ordered mapping on a real LocalCluster (127.0.0.1 only),
errors re-raised, and a cluster lab run equal to a local run of the same seed."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterator
from dataclasses import fields

import numpy as np
import pytest

from ferry_gcs.errors import ConfigError
from ferry_gcs.experiments.cluster import (
    local_cluster,
    local_workers,
    run_lab_on_cluster,
    run_on_cluster,
)
from ferry_gcs.experiments.protocols import protocol
from ferry_gcs.experiments.results import LabResults
from ferry_gcs.experiments.runner import run_lab


@pytest.fixture(scope="module")
def scheduler() -> Iterator[str]:
    """One LocalCluster of 2 processes for the module, reached by its tcp:// address."""
    cluster = local_cluster(2)
    try:
        yield cluster.scheduler_address
    finally:
        cluster.close()


def test_addresses() -> None:
    assert local_workers("local:3") == 3
    assert local_workers("tcp://10.0.0.5:8786") is None
    for bad in ("local:0", "local:", "local:two", "local:-1", " "):
        with pytest.raises(ConfigError, match="--cluster"):
            local_workers(bad)


def test_local_cluster_is_loopback_only_without_dashboard() -> None:
    cluster = local_cluster(1)
    try:
        assert cluster.scheduler_address.startswith("tcp://127.0.0.1:")
        workers = list(cluster.scheduler_info["workers"])
        assert len(workers) == 1 and workers[0].startswith("tcp://127.0.0.1:")
        # Its only HTTP service (health/metrics; the dashboard itself is off) is on loopback.
        assert {s.address for s in cluster.scheduler.services.values()} <= {"127.0.0.1"}
    finally:
        cluster.close()


def test_results_come_back_in_task_order(scheduler: str) -> None:
    done: list[int] = []
    tasks = [10, 3, 7, 0, 5]
    out = run_on_cluster(scheduler, tasks, math.factorial, on_done=done.append)
    assert out == [3628800, 6, 5040, 1, 120]
    assert sorted(done) == sorted(tasks)
    assert run_on_cluster(scheduler, [], math.factorial) == []


def test_a_task_error_is_reraised(scheduler: str) -> None:
    with pytest.raises(ValueError, match="negative"):
        run_on_cluster(scheduler, [4, -1], math.factorial)


def _assert_same(a: LabResults, b: LabResults) -> None:
    for f in fields(LabResults):
        x, y = getattr(a, f.name), getattr(b, f.name)
        if isinstance(x, np.ndarray):
            np.testing.assert_array_equal(x, y, err_msg=f.name)
    assert a.algorithms == b.algorithms and a.seed == b.seed and len(a.samples) == len(b.samples)


def test_cluster_lab_equals_local_lab() -> None:
    # local:2 path (the cluster is started and closed by the call); 3 experiments over 2 tasks.
    spec = dataclasses.replace(protocol("single-node"), algorithms=("reference", "pgrl"))
    kw = {"seed": 9, "n_experiments": 3, "n_runs": 1, "n_trials": 3, "search_runs": 0}
    progress: list[int] = []
    remote = run_lab_on_cluster(spec, address="local:2", progress=progress.append, **kw)
    local = run_lab(spec, **kw)
    _assert_same(remote, local)
    assert sorted(progress) == [3, 6]  # 1 and 2 experiments × 1 run × 3 trials
    assert np.all(remote.energy_j > 0)


def test_one_task_per_experiment_on_a_scheduler(scheduler: str) -> None:
    spec = dataclasses.replace(protocol("single-node"), algorithms=("reference", "half-power"))
    kw = {"seed": 2, "n_experiments": 3, "n_runs": 1, "n_trials": 2, "search_runs": 0}
    progress: list[int] = []
    remote = run_lab_on_cluster(spec, address=scheduler, progress=progress.append, **kw)
    _assert_same(remote, run_lab(spec, **kw))
    assert progress == [2, 2, 2]


def test_cli_cluster_flag_gives_the_local_numbers(tmp_path) -> None:
    import json

    from ferry_gcs.cli import main

    common = [
        "experiment",
        "single-node",
        "--experiments",
        "2",
        "--runs",
        "1",
        "--trials",
        "4",
        "--seed",
        "9",
        "--quiet",
        "--search-runs",
        "0",
    ]
    assert main([*common, "--out", str(tmp_path / "local")]) == 0
    assert main([*common, "--out", str(tmp_path / "dask"), "--cluster", "local:2"]) == 0
    a = json.loads((tmp_path / "local" / "results.json").read_text())
    b = json.loads((tmp_path / "dask" / "results.json").read_text())
    assert a["summary"] == b["summary"] and "cma-es" in a["summary"]


def test_cli_refuses_a_bad_cluster_address(tmp_path, capsys) -> None:
    from ferry_gcs.cli import main

    rc = main(
        [
            "experiment",
            "single-node",
            "--experiments",
            "1",
            "--runs",
            "1",
            "--trials",
            "2",
            "--out",
            str(tmp_path / "x"),
            "--cluster",
            "local:0",
            "--quiet",
        ]
    )
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and "--cluster" in err[0]
