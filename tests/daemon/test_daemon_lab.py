"""The daemon's loop against a scripted vehicle flown by ``sitl_sim.core`` (no sockets).

Fast checks of what the loop promises: complete records, exact replay, retries that learn
nothing from the aborted attempt, bounded failure, resume after crashes at seeded moments, and
the same learning as the lab flying the same problem in-process.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from ferry_gcs.config import MissionSpec
from ferry_gcs.config.problem import problem_info
from ferry_gcs.daemon.records import TrialRecord
from ferry_gcs.daemon.service import DaemonSettings, LearningDaemon, RunFailed
from ferry_gcs.daemon.store import ResumePoint, RunStore
from ferry_gcs.replay import replay_run
from sitl_sim.core.spec import World
from tests.daemon.lab_epoch import assert_same_first_epoch, lab_first_epoch
from tests.daemon.lab_vehicle import LabVehicle

SEED = 5
FRESH = ResumePoint(trials=(), checkpoint=None, reference=None)
RECORD_KEYS = {
    "trial",
    "tour_id",
    "attempts",
    "theta_waypoints_before_m",
    "proposal",
    "setup",
    "pushed",
    "report",
    "update",
    "theta_waypoints_after_m",
    "meta",
    "summary",
    "wall_s",
    "ended_by",
}


def _run(
    tmp_path: Path,
    name: str,
    mission: MissionSpec,
    world: World,
    *,
    trials: int,
    algorithm: str = "pgrl",
    faults: dict[tuple[int, int], str] | None = None,
    max_attempts: int = 3,
) -> tuple[RunStore, LabVehicle, list[TrialRecord]]:
    store = RunStore(tmp_path / name)
    store.create(
        mission=mission, command=["test"], seeds={"gcs": SEED, "sitl": SEED, "algorithm": algorithm}
    )
    vehicle = LabVehicle(world, mission, seed=SEED, faults=faults)
    daemon = LearningDaemon(
        mission,
        store,
        vehicle,
        DaemonSettings(algorithm=algorithm, trials=trials, seed=SEED, max_attempts=max_attempts),
    )
    return store, vehicle, daemon.run(FRESH)


def _stable(record: TrialRecord) -> dict[str, Any]:
    # Wall times and attempt counts legitimately differ between a faulty and a clean run.
    rec = record.to_dict()
    return {k: v for k, v in rec.items() if k not in ("wall_s", "attempts")} | {
        "summary": {k: v for k, v in rec["summary"].items() if k != "attempts"}
    }


@pytest.fixture(scope="module")
def clean_run(
    tmp_path_factory: pytest.TempPathFactory, mission: MissionSpec, world: World
) -> tuple[RunStore, list[TrialRecord]]:
    store, _, recs = _run(tmp_path_factory.mktemp("clean"), "run", mission, world, trials=12)
    return store, recs


def test_twelve_complete_records_and_exact_replay(clean_run: tuple[RunStore, list[Any]]) -> None:
    store, _recs = clean_run
    logged = store.trials()
    assert len(logged) == 12 and [r.trial for r in logged] == list(range(12))
    lines = store.file("trials.jsonl").read_text().splitlines()
    assert all(set(json.loads(line)) == RECORD_KEYS for line in lines)
    # The typed record writes back exactly the line it was read from.
    assert [json.dumps(r.to_dict(), separators=(",", ":")) for r in logged] == lines
    reference, checkpoint = store.reference(), store.checkpoint()
    assert reference is not None and checkpoint is not None
    for name, typed in (("reference.json", reference), ("checkpoint.json", checkpoint)):
        assert json.dumps(typed.to_dict(), indent=1) + "\n" == store.file(name).read_text()
    assert all(r.update.reward is not None and not r.report.aborted for r in logged)
    # Epochs of 4: PGRL steps on trials 4, 8, 12 (1-based) and only there.
    assert [r.update.epoch_step for r in logged] == [i % 4 == 3 for i in range(12)]
    assert logged[3].update.theta_power_after != logged[3].update.theta_power_before
    result = replay_run(store.path)
    assert result.ok and result.trials == 12 and result.final_state_matches is True


def test_replay_catches_a_doctored_log(
    clean_run: tuple[RunStore, list[Any]], tmp_path: Path
) -> None:
    store, _ = clean_run
    copy = RunStore(tmp_path / "doctored")
    copy.path.mkdir()
    for f in store.path.iterdir():
        (copy.path / f.name).write_bytes(f.read_bytes())
    lines = copy.file("trials.jsonl").read_text().splitlines()
    rec = json.loads(lines[5])
    rec["report"]["nodes"][0]["energy_j"] *= 1.01  # a report the learner never saw
    lines[5] = json.dumps(rec)
    copy.file("trials.jsonl").write_text("\n".join(lines) + "\n")
    result = replay_run(copy.path)
    assert not result.ok
    assert result.mismatches[0].startswith("trial 6: update: reward")  # lines[5]: 1-based 6


def test_faults_are_retried_and_learn_nothing(
    tmp_path: Path, mission: MissionSpec, world: World, clean_run: tuple[RunStore, list[Any]]
) -> None:
    faults = {(2, 1): "follow", (5, 1): "upload", (5, 2): "start", (9, 1): "report"}
    store, vehicle, recs = _run(tmp_path, "faulty", mission, world, trials=12, faults=faults)
    assert [r.attempts for r in recs] == [1, 1, 2, 1, 1, 3, 1, 1, 1, 2, 1, 1]
    clean_store, clean = clean_run
    assert [_stable(r) for r in recs] == [_stable(r) for r in clean]
    cp, clean_cp = store.checkpoint(), clean_store.checkpoint()
    assert cp is not None and clean_cp is not None and cp.agent == clean_cp.agent
    # A report fault comes after the flight: tour 9 was flown twice, every other tour once.
    assert vehicle.flown.count(9) == 2 and vehicle.flown.count(2) == 1


def test_a_tour_failing_every_attempt_fails_the_run(
    tmp_path: Path, mission: MissionSpec, world: World
) -> None:
    faults = {(1, a): "follow" for a in (1, 2)}
    with pytest.raises(RunFailed, match=r"tour 1 failed 2 times; last: follow: scripted fault"):
        _run(tmp_path, "doomed", mission, world, trials=4, faults=faults, max_attempts=2)
    assert len(RunStore(tmp_path / "doomed").trials()) == 1  # trial 0 stays done


class _Crash(BaseException):
    """A simulated SIGKILL: nothing after it runs."""


class _CrashingStore(RunStore):
    def __init__(self, path: Path, crash: tuple[int, str]) -> None:
        super().__init__(path)
        self.crash = crash

    def append_trial(self, record: TrialRecord) -> None:
        if self.crash == (record.trial, "torn"):
            with open(self.file("trials.jsonl"), "a") as fh:
                fh.write(json.dumps(record.to_dict())[:40])
            raise _Crash
        super().append_trial(record)
        if self.crash == (record.trial, "after_append"):
            raise _Crash


def test_resume_after_crashes_at_seeded_moments(
    tmp_path: Path, mission: MissionSpec, world: World, clean_run: tuple[RunStore, list[Any]]
) -> None:
    rng = np.random.default_rng(2024)
    trials_at = sorted(rng.choice(12, size=3, replace=False).tolist())
    kinds = rng.choice(["mid_tour", "torn", "after_append"], size=3).tolist()
    path = tmp_path / "crashy"
    RunStore(path).create(
        mission=mission, command=["t"], seeds={"gcs": SEED, "sitl": SEED, "algorithm": "pgrl"}
    )
    settings = DaemonSettings(algorithm="pgrl", trials=12, seed=SEED)
    for trial, kind in [*zip(trials_at, kinds, strict=True), (None, None)]:
        store = _CrashingStore(path, (trial, kind))
        point = store.resume(command=["t", "--resume"])

        def before(tour_id: int, attempt: int, trial: Any = trial, kind: Any = kind) -> None:
            if (tour_id, kind) == (trial, "mid_tour"):
                raise _Crash

        daemon = LearningDaemon(
            mission, store, LabVehicle(world, mission, seed=SEED), settings, before_attempt=before
        )
        if trial is None:
            daemon.run(point)
        else:
            with pytest.raises(_Crash):
                daemon.run(point)
    clean_store, clean = clean_run
    final = RunStore(path)
    assert [_stable(r) for r in final.trials()] == [_stable(r) for r in clean]
    assert final.read_json("checkpoint.json") == clean_store.read_json("checkpoint.json")


def test_daemon_learns_what_the_lab_learns(
    mission: MissionSpec, world: World, clean_run: tuple[RunStore, list[Any]]
) -> None:
    store, recs = clean_run
    d_max_m, update = lab_first_epoch(mission, world, SEED)
    reference = store.reference()
    assert reference is not None and d_max_m == pytest.approx(reference.d_max_m, abs=0.25)
    # The daemon's tours differ from the lab's only by degE7 waypoints and REAL32 params; the
    # steps themselves are real moves.
    assert_same_first_epoch(recs[3].update, update)
    moved_m = np.linalg.norm(
        np.subtract(update.theta_waypoints_after_m, update.theta_waypoints_before_m)
    )
    assert moved_m == pytest.approx(mission.learner.waypoint_step_m)


def test_a_finished_run_extends_to_the_run_it_would_have_been(
    clean_run: tuple[RunStore, list[Any]], tmp_path: Path, mission: MissionSpec, world: World
) -> None:
    """--resume --trials 12 on a run that ended at 7 flies trials 8-12 as a 12-trial run does."""
    store, _ = _run(tmp_path, "short", mission, world, trials=7)[:2]
    assert store.read_json("checkpoint.json")["run_ended"] is True
    point = store.resume(command=["t", "--resume", "--trials", "12"])
    daemon = LearningDaemon(
        mission,
        store,
        LabVehicle(world, mission, seed=SEED),
        DaemonSettings(algorithm="pgrl", trials=12, seed=SEED),
    )
    daemon.run(point)
    clean, _ = clean_run
    assert [_stable(r) for r in store.trials()] == [_stable(r) for r in clean.trials()]
    ended, want = store.read_json("checkpoint.json"), clean.read_json("checkpoint.json")
    assert ended["run_ended"] is True and ended["trials_done"] == 12
    assert ended["agent"] == want["agent"] and ended["run_update"] == want["run_update"]
    assert replay_run(store.path).ok


def test_a_run_folder_older_than_a_setting_replays_and_extends_as_it_flew(
    tmp_path: Path, mission: MissionSpec, world: World
) -> None:
    """A folder flown before `power_cliff_width` existed (constant α_e, i.e. width 0) lacks the
    setting in its checkpoint and its mission.yaml; today's default (0.5) must not be applied
    to it. (Before the checkpoint's settings were used, replay mismatched from trial 4 on.)"""
    import dataclasses

    import yaml

    old = dataclasses.replace(
        mission, learner=dataclasses.replace(mission.learner, power_cliff_width=0.0)
    )
    assert mission.learner.power_cliff_width > 0.0  # the default the old folder never knew
    store, _, recs = _run(tmp_path, "old", old, world, trials=7)
    twelve, _, _ = _run(tmp_path, "old12", old, world, trials=12)
    assert any(r.update.epoch_step for r in recs)  # a power step: where the width acts
    for name in ("power_cliff_width", "power_cliff_floor"):  # age the folder
        cp = store.read_json("checkpoint.json")
        del cp["agent"]["config"][name]
        store.file("checkpoint.json").write_text(json.dumps(cp, indent=1) + "\n")
        doc = yaml.safe_load(store.file("mission.yaml").read_text())
        del doc["learner"][name]
        store.file("mission.yaml").write_text(yaml.safe_dump(doc, sort_keys=False))

    result = replay_run(store.path)
    assert result.ok and result.final_state_matches is True, result.mismatches
    assert result.settings_note is not None and "power_cliff_width 0.0 (today 0.5)" in (
        result.settings_note
    )
    # Extended with today's mission (default width 0.5): the run goes on as it flew.
    point = store.resume(command=["t", "--resume", "--trials", "12"])
    LearningDaemon(
        mission,
        store,
        LabVehicle(world, mission, seed=SEED),
        DaemonSettings(algorithm="pgrl", trials=12, seed=SEED),
    ).run(point)
    assert [_stable(r) for r in store.trials()] == [_stable(r) for r in twelve.trials()]


def test_the_daemon_exploit_policy_is_the_learning_agent_greedy_one_margin_included(
    tmp_path: Path, mission: MissionSpec, world: World
) -> None:
    """`ferry-gcs run --exploit`'s policy (from the run folder) equals `Agent.greedy_proposal`
    of the agent that learned it (what the lab's exploit lanes fly), the margin's recent tours
    included. A 0.5 margin makes tours past d_max/2 count, so the margin acts here."""
    import dataclasses

    from ferry_gcs.daemon.exploit import exploit_agent, learned_policy
    from ferry_gcs.daemon.service import refeed_trial
    from ferry_gcs.learning import make_agent

    learner = dataclasses.replace(mission.learner, exploit_margin=0.5, exploit_window=5)
    margined = dataclasses.replace(mission, learner=learner)
    store, _, recs = _run(tmp_path, "learned", margined, world, trials=9)
    reference = store.reference()
    assert reference is not None
    agent = make_agent("pgrl", learner, seed=SEED)
    agent.start_run(
        problem_info(margined, d_max_m=reference.d_max_m, reference_energy_j=reference.energy_j)
    )
    for rec in recs:
        refeed_trial(agent, rec)
    greedy = agent.greedy_proposal()
    flown = exploit_agent(learned_policy(store.path, margined), learner).proposal
    assert flown == greedy
    unmargined = dataclasses.replace(learner, exploit_margin=None)
    plain = exploit_agent(learned_policy(store.path, margined), unmargined).proposal
    assert [p.p_target_frac for p in plain.power] != [p.p_target_frac for p in flown.power]
