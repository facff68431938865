"""A tour cut short at d_hardmax is the range limit, not a fault: logged unlearned, run goes on.

The shipped single-node mission flies tours of 58.75-61.0 m (Reference 59.5 m, d_max 119 m);
with ``d_hardmax_m`` = 60.1 m the Reference passes and the longer exploration draws abort. Each
such trial is logged once (no retry), learns nothing, and the next trial is a fresh draw; faults
are still retried with the same draw.
"""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path
from typing import Any

import pytest

from ferry_gcs.config import MissionSpec
from ferry_gcs.daemon.records import TrialRecord
from ferry_gcs.daemon.service import DaemonSettings, LearningDaemon, RunFailed
from ferry_gcs.daemon.store import RunStore
from ferry_gcs.learning.trial import TourReport
from ferry_gcs.replay import replay_run
from sitl_sim.core.spec import World
from tests.daemon.lab_vehicle import LabVehicle
from tests.daemon.test_daemon_lab import FRESH, SEED, _Crash, _CrashingStore, _run

HARD_M = 60.1
TRIALS = 12


@pytest.fixture(scope="module")
def short_mission(mission: MissionSpec) -> MissionSpec:
    return dataclasses.replace(mission, d_hardmax_m=HARD_M)


@pytest.fixture(scope="module")
def hard_run(
    tmp_path_factory: pytest.TempPathFactory, short_mission: MissionSpec, world: World
) -> tuple[RunStore, LabVehicle, list[TrialRecord]]:
    return _run(tmp_path_factory.mktemp("hard"), "run", short_mission, world, trials=TRIALS)


def _aborted(recs: list[TrialRecord]) -> list[int]:
    return [r.trial for r in recs if r.report.aborted]


def _text(recs: list[TrialRecord]) -> list[str]:
    # Aborted trials carry a NaN summary reward (NaN != NaN): compare the JSON text instead.
    return [json.dumps({k: v for k, v in r.to_dict().items() if k != "wall_s"}) for r in recs]


def test_run_completes_and_aborted_trials_learn_nothing(
    hard_run: tuple[RunStore, LabVehicle, list[TrialRecord]],
) -> None:
    store, vehicle, _recs = hard_run
    logged = store.trials()
    assert [r.trial for r in logged] == list(range(TRIALS))
    aborted = _aborted(logged)
    assert 2 <= len(aborted) <= TRIALS - 4  # the limit bites, and the run still learns
    # The Reference first, then every tour flown once: no retry of an abort.
    assert vehicle.flown[1:] == list(range(TRIALS))
    for r in logged:
        u = r.update
        if r.trial in aborted:
            assert r.report.length_m >= HARD_M and r.ended_by == "d_hardmax"
            assert u.aborted and u.reward is None and not u.epoch_step
            assert math.isnan(r.summary.reward) and r.attempts == 1
            assert u.theta_power_after == u.theta_power_before
            assert r.theta_waypoints_after_m == r.theta_waypoints_before_m
        else:
            assert r.report.length_m < HARD_M and u.reward is not None
    # Epochs of 4 count learned trials only: the PGRL step lands on every 4th of them.
    learned = [r for r in logged if r.trial not in aborted]
    assert [r.update.epoch_step for r in learned] == [i % 4 == 3 for i in range(len(learned))]
    assert [r.update.trial for r in learned] == list(range(1, len(learned) + 1))
    cp = store.checkpoint()
    assert cp is not None and cp.run_update is not None
    assert cp.trials_done == TRIALS and cp.run_update.trials == len(learned)


def test_the_trial_after_an_abort_is_a_fresh_draw(
    hard_run: tuple[RunStore, LabVehicle, list[TrialRecord]],
) -> None:
    _, _, recs = hard_run
    for k in _aborted(recs):
        if k + 1 < TRIALS:
            assert recs[k + 1].proposal.waypoints_m != recs[k].proposal.waypoints_m


def test_replay_of_a_run_with_aborts_is_exact(
    hard_run: tuple[RunStore, LabVehicle, list[TrialRecord]],
) -> None:
    store, _, _ = hard_run
    result = replay_run(store.path)
    assert result.ok and result.trials == TRIALS and result.final_state_matches is True


def test_resume_across_aborted_trials(
    tmp_path: Path,
    short_mission: MissionSpec,
    world: World,
    hard_run: tuple[RunStore, LabVehicle, list[Any]],
) -> None:
    clean_store, _, clean = hard_run
    first = _aborted(clean)[0]
    # Crash right after logging an aborted trial (its checkpoint lost: resume re-derives it,
    # discard included), then mid-way through the trial after it.
    crashes = [(first, "after_append"), (first + 1, "torn"), (None, None)]
    path = tmp_path / "crashy"
    RunStore(path).create(
        mission=short_mission, command=["t"], seeds={"gcs": SEED, "sitl": SEED, "algorithm": "pgrl"}
    )
    settings = DaemonSettings(algorithm="pgrl", trials=TRIALS, seed=SEED)
    for crash in crashes:
        store = _CrashingStore(path, crash)
        daemon = LearningDaemon(
            short_mission, store, LabVehicle(world, short_mission, seed=SEED), settings
        )
        point = store.resume(command=["t", "--resume"])
        if crash[0] is None:
            daemon.run(point)
        else:
            with pytest.raises(_Crash):
                daemon.run(point)
    final = RunStore(path)
    assert _text(final.trials()) == _text(clean)
    assert final.read_json("checkpoint.json") == clean_store.read_json("checkpoint.json")
    assert replay_run(path).ok


class _ShortAbortVehicle(LabVehicle):
    """Reports tour 3's first attempt ABORTED well short of d_hardmax (an RTL: a fault)."""

    def fetch_report(self, tour_id: int, *, nonce: int | None = None) -> TourReport:
        report = super().fetch_report(tour_id, nonce=nonce)
        if tour_id == 3 and self.attempts[3] == 1:
            return dataclasses.replace(report, aborted=True, length_m=30.0)
        return report


def test_an_abort_short_of_d_hardmax_is_a_fault_and_retried(
    tmp_path: Path,
    short_mission: MissionSpec,
    world: World,
    hard_run: tuple[RunStore, LabVehicle, list[Any]],
) -> None:
    _, _, clean = hard_run
    store = RunStore(tmp_path / "rtl")
    store.create(
        mission=short_mission, command=["t"], seeds={"gcs": SEED, "sitl": SEED, "algorithm": "pgrl"}
    )
    vehicle = _ShortAbortVehicle(world, short_mission, seed=SEED)
    recs = LearningDaemon(
        short_mission, store, vehicle, DaemonSettings(algorithm="pgrl", trials=6, seed=SEED)
    ).run(FRESH)
    assert [r.attempts for r in recs] == [1, 1, 1, 2, 1, 1]
    assert vehicle.flown.count(3) == 2
    # The retry flew the same draw: the run is the clean one's first six trials.
    assert [r.proposal for r in recs] == [r.proposal for r in clean[:6]]


def test_a_reference_tour_past_d_hardmax_fails_the_run(
    tmp_path: Path, mission: MissionSpec, world: World
) -> None:
    # The Reference (59.5 m) defines d_max: cut short, there is nothing to learn against.
    tight = dataclasses.replace(mission, d_hardmax_m=59.0)
    with pytest.raises(RunFailed, match=r"failed 2 times; last: .*aborted it"):
        _run(tmp_path, "tight", tight, world, trials=2, max_attempts=2)
