"""The lab job's shortcut: deterministic lanes (σ = 0) fly once per run, with the same numbers."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from ferry_gcs.experiments import job
from ferry_gcs.experiments.job import JobSpec, run_job
from ferry_gcs.experiments.protocols import protocol

RECORD_FIELDS = (
    "energy_j",
    "length_m",
    "reference_energy_j",
    "reference_length_m",
    "d_max_m",
    "quality",
    "theta_meta",
    "shannon_efficiency",
    "oracle_reference_j",
    "exploit_energy_j",
    "exploit_length_m",
)


def _spec(n_trials: int = 6, **kw) -> JobSpec:
    return JobSpec(
        protocol=protocol("single-node"),
        seed=3,
        n_experiments=2,
        experiments=(0, 1),
        n_runs=2,
        n_trials=n_trials,
        search_runs=0,
        **kw,
    )


@pytest.fixture(scope="module")
def flown_every_trial() -> list:
    return run_job(_spec(reuse_deterministic=False))


def test_reference_trials_equal_the_runs_reference_tour(flown_every_trial: list) -> None:
    # Flown afresh every trial (no reuse): the Reference agent's tour is the start-of-run
    # Reference tour to the last bit, trial after trial (fixed waypoints, σ = 0, and d_max =
    # 2 × that tour's length is never reached).
    algos = protocol("single-node").algorithms
    ref, half = algos.index("reference"), algos.index("half-power")
    for rec in flown_every_trial:
        n_trials = rec.energy_j.shape[-1]
        np.testing.assert_array_equal(
            rec.energy_j[ref], np.repeat(rec.reference_energy_j[:, None], n_trials, 1)
        )
        np.testing.assert_array_equal(
            rec.length_m[ref], np.repeat(rec.reference_length_m[:, None], n_trials, 1)
        )
        # Half-power has σ = 0 as well but explores its waypoints (eq. 8): not a repeat.
        assert np.all(np.ptp(rec.energy_j[half], axis=1) > 0.0)
        assert np.all(np.ptp(rec.energy_j[algos.index("pgrl")], axis=1) > 0.0)


def test_reuse_gives_the_same_records_and_skips_the_repeats(
    flown_every_trial: list, monkeypatch: pytest.MonkeyPatch
) -> None:
    lanes_flown: list[int] = []
    real = job.fly_tours

    def counting(worlds, plans, rngs, **kw):
        lanes_flown.append(len(worlds))
        return real(worlds, plans, rngs, **kw)

    monkeypatch.setattr(job, "fly_tours", counting)
    reused = run_job(_spec())
    for a, b in zip(reused, flown_every_trial, strict=True):
        for f in RECORD_FIELDS:
            assert np.array_equal(getattr(a, f), getattr(b, f)), f
    # Per run: one Reference batch (2 lanes), then 6 trials × 2 experiments × 6 algorithms, less
    # the 2 Reference lanes on trials 1-4 (they fly on trial 0 and on the recorded last one),
    # then the exploit batch: every lane's learned mean policy once.
    per_run = [2] + [12] + [10] * 4 + [12] + [12]
    assert lanes_flown == per_run * 2


def test_reuse_keeps_jobs_independent_of_grouping() -> None:
    # Results depend on the seed only: one job of both experiments = two jobs of one each.
    both = run_job(_spec(n_trials=5))
    alone = [run_job(dataclasses.replace(_spec(n_trials=5), experiments=(e,)))[0] for e in (0, 1)]
    for a, b in zip(both, alone, strict=True):
        for f in RECORD_FIELDS:
            assert np.array_equal(getattr(a, f), getattr(b, f)), f
