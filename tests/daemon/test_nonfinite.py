"""Non-finite numbers never reach θ or the disk, and an implausible report is a retried fault.

Scripted lab vehicle (sitl_sim.core flies the tours) that lies on chosen attempts: the lie is
refused (faults.jsonl says why), the same tour is flown again honestly, and the run's records
equal a clean run's. The Agent and the checkpoint writer refuse NaN themselves (a bug if it
ever gets there), and a run folder holding a NaN (an older ferry wrote it) fails resume and
replay with one line naming the trial.
"""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path
from typing import Any

import pytest

from ferry_gcs.config import MissionSpec
from ferry_gcs.daemon.records import CHECKPOINT_VERSION, Checkpoint
from ferry_gcs.daemon.service import DaemonSettings, LearningDaemon, RunFailed
from ferry_gcs.daemon.store import RunStore
from ferry_gcs.daemon.tour_setup import REFERENCE_TOUR_ID
from ferry_gcs.errors import ConfigError
from ferry_gcs.learning import make_agent
from ferry_gcs.learning.trial import TourReport
from ferry_gcs.replay import replay_run
from sitl_sim.core.spec import World
from tests.daemon.lab_vehicle import LabVehicle
from tests.daemon.test_daemon_lab import FRESH, SEED, _run, _stable


def _nan_energy(r: TourReport) -> TourReport:
    return dataclasses.replace(
        r, nodes=(dataclasses.replace(r.nodes[0], energy_j=math.nan), *r.nodes[1:])
    )


def _nan_eligibility(r: TourReport) -> TourReport:
    return dataclasses.replace(
        r,
        nodes=(
            dataclasses.replace(r.nodes[0], eligibility=(math.nan, r.nodes[0].eligibility[1])),
            *r.nodes[1:],
        ),
    )


LIES = {
    0: lambda r: dataclasses.replace(r, length_m=math.nan),
    1: _nan_energy,
    2: lambda r: dataclasses.replace(r, duration_s=-1.0),
    3: _nan_eligibility,
    4: lambda r: dataclasses.replace(r, length_m=5.0),  # shorter than a -> c (40 m)
    5: lambda r: dataclasses.replace(r, nodes=()),
}


class LyingVehicle(LabVehicle):
    """Tells ``lies[tour_id]`` on the first attempt of that tour; honest afterwards."""

    def __init__(
        self, *args: Any, lies: dict[int, Any], every_attempt: bool = False, **kw: Any
    ) -> None:
        super().__init__(*args, **kw)
        self.lies = lies
        self.every_attempt = every_attempt

    def fetch_report(self, tour_id: int, *, nonce: int | None = None) -> TourReport:
        report = super().fetch_report(tour_id, nonce=nonce)
        lie = self.lies.get(tour_id)
        if lie is not None and (self.every_attempt or self.attempts.get(tour_id) == 1):
            return lie(report)
        return report


def _daemon(
    path: Path, mission: MissionSpec, vehicle: LabVehicle, *, trials: int
) -> tuple[RunStore, LearningDaemon]:
    store = RunStore(path)
    store.create(
        mission=mission, command=["test"], seeds={"gcs": SEED, "sitl": SEED, "algorithm": "pgrl"}
    )
    return store, LearningDaemon(
        mission, store, vehicle, DaemonSettings(algorithm="pgrl", trials=trials, seed=SEED)
    )


def test_each_lie_is_refused_retried_and_nothing_of_it_learned(
    tmp_path: Path, mission: MissionSpec, world: World
) -> None:
    trials = len(LIES)
    _, _, clean = _run(tmp_path, "clean", mission, world, trials=trials)
    vehicle = LyingVehicle(world, mission, seed=SEED, lies=LIES)
    store, daemon = _daemon(tmp_path / "lied", mission, vehicle, trials=trials)
    lied = daemon.run(FRESH)
    assert [_stable(r) for r in lied] == [_stable(r) for r in clean]
    assert [r.attempts for r in lied] == [2] * trials
    faults = [json.loads(line) for line in store.file("faults.jsonl").read_text().splitlines()]
    assert [(f["tour_id"], f["attempt"], f["kind"]) for f in faults] == [
        (k, 1, "ImplausibleReport") for k in range(trials)
    ]
    reasons = [f["reason"] for f in faults]
    assert "length_m nan is not a finite number" in reasons[0]
    assert "node 0 energy_j nan is not a finite number" in reasons[1]
    assert "duration_s -1.0 is not positive" in reasons[2]
    assert "node 0 eligibility[0] nan is not a finite number" in reasons[3]
    assert "shorter than the straight distance a -> c (40.000 m" in reasons[4]
    assert "0 node records, the mission has 1 nodes" in reasons[5]
    text = (
        store.file("trials.jsonl").read_text()
        + store.file("checkpoint.json").read_text()
        + store.file("reference.json").read_text()
    )
    assert "NaN" not in text


def test_a_lie_on_every_attempt_ends_the_run_with_one_line(
    tmp_path: Path, mission: MissionSpec, world: World
) -> None:
    vehicle = LyingVehicle(world, mission, seed=SEED, lies={1: LIES[1]}, every_attempt=True)
    store, daemon = _daemon(tmp_path / "run", mission, vehicle, trials=3)
    with pytest.raises(RunFailed) as info:
        daemon.run(FRESH)
    msg = str(info.value)
    assert "\n" not in msg
    assert msg.startswith(
        "tour 1 failed 3 times; last: tour 1: implausible report: node 0 energy_j nan"
    )
    assert [r.trial for r in store.trials()] == [0]


@pytest.mark.parametrize(
    ("lie", "reason"),
    [
        (
            lambda r: dataclasses.replace(
                r, nodes=tuple(dataclasses.replace(n, energy_j=0.0) for n in r.nodes)
            ),
            "Reference tour: total energy 0.0 J",
        ),
        (_nan_energy, "energy_j nan"),
        (lambda r: dataclasses.replace(r, length_m=math.inf), "length_m inf"),
    ],
)
def test_an_implausible_reference_never_becomes_d_max(
    tmp_path: Path, mission: MissionSpec, world: World, lie: Any, reason: str
) -> None:
    # Every attempt lies: the run fails before any trial, and no reference.json is written.
    # (A 1e30 m Reference needs the watched flight to refuse it: tests/daemon/test_hostile.py.)
    vehicle = LyingVehicle(
        world, mission, seed=SEED, lies={REFERENCE_TOUR_ID: lie}, every_attempt=True
    )
    store, daemon = _daemon(tmp_path / "run", mission, vehicle, trials=2)
    with pytest.raises(RunFailed, match=f"tour {REFERENCE_TOUR_ID} failed 3 times") as info:
        daemon.run(FRESH)
    assert reason in str(info.value)
    assert not store.file("reference.json").exists()
    assert store.trials() == []


def test_the_agent_refuses_a_non_finite_reward(mission: MissionSpec) -> None:
    from ferry_gcs.daemon.service import problem_info
    from ferry_gcs.learning.trial import NodeReport

    agent = make_agent("pgrl", mission.learner, seed=SEED)
    agent.start_run(problem_info(mission, d_max_m=119.0, reference_energy_j=1000.0))
    agent.propose()
    node = NodeReport(energy_j=400.0, delivered_bits=20.0, req_bits=20.0, eligibility=(0.1, 0.2))
    honest = TourReport(tour_id=0, length_m=59.5, duration_s=59.5, nodes=(node,), failsafe=False)
    state = json.dumps(agent.state())
    with pytest.raises(ValueError, match="tour 0: non-finite length_m nan"):
        agent.observe(dataclasses.replace(honest, length_m=math.nan))
    nan_energy = dataclasses.replace(honest, nodes=(dataclasses.replace(node, energy_j=math.nan),))
    with pytest.raises(ValueError, match=r"tour 0: non-finite reward nan \(length 59.5, "):
        agent.observe(nan_energy)
    nan_elig = dataclasses.replace(
        honest, nodes=(dataclasses.replace(node, eligibility=(math.nan, 0.2)),)
    )
    with pytest.raises(ValueError, match=r"tour 0: non-finite node 0 eligibility \(nan, 0.2\)"):
        agent.observe(nan_elig)
    assert json.dumps(agent.state()) == state  # nothing of either reached θ
    agent.observe(honest)


def test_the_checkpoint_writer_refuses_nan(tmp_path: Path, mission: MissionSpec) -> None:
    store = RunStore(tmp_path / "run")
    store.create(
        mission=mission, command=["test"], seeds={"gcs": 1, "sitl": 1, "algorithm": "pgrl"}
    )

    def checkpoint(agent: dict[str, Any]) -> Checkpoint:
        return Checkpoint(
            version=CHECKPOINT_VERSION,
            algorithm="pgrl",
            trials_done=1,
            run_ended=False,
            d_max_m=119.0,
            agent=agent,
            run_update=None,
        )

    with pytest.raises(ValueError, match=r"refusing to write NaN at \.agent\.theta\[1\]"):
        store.write_checkpoint(checkpoint({"theta": [1.0, math.nan]}))
    assert not store.file("checkpoint.json").exists()
    store.write_checkpoint(checkpoint({"rt_db": -math.inf}))  # legal (Half-power's R_T)


def _doctor(path: Path, key: str) -> None:
    # What an older ferry could write: a NaN energy in trial 1's report.
    lines = path.read_text().splitlines()
    rec = json.loads(lines[1])
    rec["report"]["nodes"][0][key] = math.nan
    lines[1] = json.dumps(rec, allow_nan=True)
    path.write_text("\n".join(lines) + "\n")


def test_a_logged_nan_fails_resume_and_replay_with_one_line(
    tmp_path: Path, mission: MissionSpec, world: World
) -> None:
    store, _, _ = _run(tmp_path, "run", mission, world, trials=3)
    _doctor(store.file("trials.jsonl"), "energy_j")
    with pytest.raises(ConfigError) as info:
        replay_run(store.path)
    assert str(info.value) == (
        f"{store.path / 'trials.jsonl'}: trial 1: report: node 0 energy_j nan is not a finite "
        "number (recorded by an older version?); this run folder cannot be resumed or replayed"
    )
    point = store.resume(command=["test", "--resume"])
    daemon = LearningDaemon(
        mission,
        store,
        LabVehicle(world, mission, seed=SEED),
        DaemonSettings(algorithm="pgrl", trials=5, seed=SEED),
    )
    with pytest.raises(ConfigError, match="trial 1: report: node 0 energy_j nan"):
        daemon.run(point)
    assert len(store.trials()) == 3  # nothing lost


def test_a_reference_with_a_nan_fails_resume_and_replay(
    tmp_path: Path, mission: MissionSpec, world: World
) -> None:
    store, _, _ = _run(tmp_path, "run", mission, world, trials=2)
    ref = json.loads(store.file("reference.json").read_text())
    ref["energy_j"] = math.nan
    store.file("reference.json").write_text(json.dumps(ref))
    with pytest.raises(
        ConfigError,
        match=r"reference.json: Reference tour: energy_j nan is not "
        "a positive finite number",
    ):
        replay_run(store.path)
