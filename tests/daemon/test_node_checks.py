"""Cross-checks of the vehicle's node claims (untrusted peer), and the fresh run's folder.

- A tour report whose FERRY_TOUR_NODE names another node component than the map sent that
  node's params to is not learned from: the attempt is retried like any other fault, and the
  run learns exactly what a run without the bad report learns.
- A node whose own req_bits (FERRY_NODE_INFO) differs from the mission's is one warning line
  per session; the radio still gets the mission's REQi.
- "No FERRY_NODE_INFO" is asked once per session, not again before every retry.
- A fresh run that fails the node map removes only what its session created.

The five-node world lists n1..n5 (components 25..29); the missions here list them reversed.
"""

from __future__ import annotations

import dataclasses
import logging
from pathlib import Path
from typing import Any

import pytest
import yaml

from ferry_gcs.config import load_mission
from ferry_gcs.daemon.node_checks import ReportComponents, req_mismatches
from ferry_gcs.daemon.service import DaemonSettings, LearningDaemon, RunFailed
from ferry_gcs.daemon.session import _NewRun
from ferry_gcs.daemon.store import ResumePoint, RunStore
from ferry_gcs.daemon.tour_setup import REFERENCE_TOUR_ID, NodeMap
from ferry_gcs.errors import ConfigError, LinkError
from ferry_gcs.mavlink.messages import FerryTourNode
from ferry_gcs.mavlink.nodes import NodeDirectory, NodeInfo
from ferry_gcs.mavlink.vehicle import VehicleClient
from sitl_sim.worldfile import load_world
from tests.daemon.lab_vehicle import LabVehicle, ListenerLink
from tests.daemon.node_missions import FIVE_NODE, five_node_mission

REVERSED = (4, 3, 2, 1, 0)
FRESH = ResumePoint(trials=(), checkpoint=None, reference=None)
SWAPPED = (26, 25, 27, 28, 29)
"""Report components with radio nodes 0 and 1 swapped (the map has 25 + radio index)."""


@pytest.fixture(scope="module")
def world():
    return load_world(FIVE_NODE / "world.yaml").world


@pytest.fixture
def reversed_mission(tmp_path: Path):
    return load_mission(five_node_mission(tmp_path, REVERSED))


def _daemon(path: Path, mission, vehicle, *, trials: int) -> tuple[RunStore, LearningDaemon]:
    store = RunStore(path)
    store.create(
        mission=mission, command=["test"], seeds={"gcs": 5, "sitl": 5, "algorithm": "pgrl"}
    )
    return store, LearningDaemon(
        mission,
        store,
        vehicle,
        DaemonSettings(algorithm="pgrl", trials=trials, seed=5),
        mission_file="reversed.yaml",
    )


def _node(tour_id: int, index: int, component: int, *, src: int = 191) -> FerryTourNode:
    return FerryTourNode(
        target_system=255,
        target_component=0,
        tour_id=tour_id,
        node_index=index,
        node_count=2,
        node_component=component,
        energy_j=1.0,
        delivered_bits=1.0,
        req_bits=1.0,
        eligibility_p_target=0.0,
        eligibility_rt=0.0,
        src_system=1,
        src_component=src,
    )


# -- report node_component ----------------------------------------------------------------------
def test_report_components_check_every_record_of_the_tour() -> None:
    link = ListenerLink()
    check = ReportComponents(VehicleClient(link))  # type: ignore[arg-type]
    assert check.attached
    nodes = NodeMap(components=(26, 25), radio_index=(1, 0), by_id=True)
    # Other tours and other senders (a node component, not the radio) do not count.
    link.deliver(_node(6, 0, 99))
    link.deliver(_node(7, 0, 99, src=25))
    link.deliver(_node(7, 0, 25))
    link.deliver(_node(7, 1, 26))
    check.check(7, nodes, ("b", "a"))
    # A re-sent record of the same tour that names another component is not believed.
    link.deliver(_node(7, 1, 27))
    with pytest.raises(
        LinkError,
        match=r"^tour report: radio node 1 \('b'\) is reported as "
        r"component 27, but its params went to component 26$",
    ):
        check.check(7, nodes, ("b", "a"))
    check.reset()
    check.check(7, nodes, ("b", "a"))
    link.deliver(_node(7, 2, 27))
    with pytest.raises(
        LinkError,
        match=r"^tour report: radio node 2 is not in the node map "
        r"\(radio indices \[0, 1\]\)$",
    ):
        check.check(7, nodes, ("b", "a"))


def test_a_vehicle_without_a_link_is_not_checked(world, mission) -> None:
    class _Deaf(LabVehicle):
        def on_report_node(self, callback: Any) -> bool:
            return False

    assert not ReportComponents(_Deaf(world, mission, seed=5)).attached


def test_a_report_naming_other_components_is_retried_and_not_learned(
    tmp_path: Path, reversed_mission, world
) -> None:
    clean = LabVehicle(world, reversed_mission, seed=5)
    _, daemon = _daemon(tmp_path / "clean", reversed_mission, clean, trials=3)
    want = daemon.run(FRESH)
    bad = LabVehicle(world, reversed_mission, seed=5, report_components={(0, 1): SWAPPED})
    _, daemon = _daemon(tmp_path / "bad", reversed_mission, bad, trials=3)
    got = daemon.run(FRESH)
    assert [r.attempts for r in got] == [2, 1, 1]
    assert bad.flown == [REFERENCE_TOUR_ID, 0, 0, 1, 2]
    for a, b in zip(want, got, strict=True):
        for key in (
            "proposal",
            "setup",
            "report",
            "update",
            "theta_waypoints_after_m",
            "theta_meta",
            "quality",
        ):
            assert getattr(a, key) == getattr(b, key), (a.trial, key)


def test_a_report_always_naming_other_components_fails_the_run(
    tmp_path: Path, reversed_mission, world
) -> None:
    vehicle = LabVehicle(
        world,
        reversed_mission,
        seed=5,
        report_components={(REFERENCE_TOUR_ID, a): SWAPPED for a in (1, 2, 3)},
    )
    store, daemon = _daemon(tmp_path / "run", reversed_mission, vehicle, trials=1)
    # Radio node 0 is n1 (mission node 4), whose params went to component 25.
    with pytest.raises(
        RunFailed,
        match=r"^tour 16777215 failed 3 times; last: tour report: "
        r"radio node 0 \('n1'\) is reported as component 26, "
        r"but its params went to component 25$",
    ):
        daemon.run(FRESH)
    assert store.reference() is None and store.trials() == []


# -- node req_bits ------------------------------------------------------------------------------
def _mission_with_req(tmp_path: Path, node_id: str, req_bits: float):
    path = five_node_mission(tmp_path, REVERSED)
    data = yaml.safe_load(path.read_text())
    for node in data["nodes"]:
        if node["id"] == node_id:
            node["req_bits"] = req_bits
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return load_mission(path)


def test_req_mismatches_compare_in_real32(reversed_mission) -> None:
    # 5e-7 is under half a REAL32 ulp at 29 (1.9e-6): the same number on the wire.
    directory = NodeDirectory(
        nodes=(
            NodeInfo(node_id="n1", component=25, node_index=0, req_bits=29.0 + 5e-7),
            NodeInfo(node_id="n3", component=27, node_index=2, req_bits=14.5),
        ),
        node_count=5,
    )
    assert req_mismatches(reversed_mission, directory) == (("n3", 14.0, 14.5),)


def test_a_node_req_unlike_the_missions_is_one_warning_per_session(
    tmp_path: Path, world, caplog: pytest.LogCaptureFixture
) -> None:
    mission = _mission_with_req(tmp_path, "n3", 15.0)  # the world's (the node's own) is 14
    vehicle = LabVehicle(world, mission, seed=5, faults={(0, 1): "follow"})
    _, daemon = _daemon(tmp_path / "run", mission, vehicle, trials=1)
    with caplog.at_level(logging.WARNING, logger="ferry_gcs.daemon.service"):
        recs = daemon.run(FRESH)
    warned = [r.getMessage() for r in caplog.records if "req_bits" in r.getMessage()]
    assert warned == [
        "the nodes' own data requirements (FERRY_NODE_INFO req_bits) differ from "
        "the mission's: n3: mission 15 bit, node 14 bit; the radio is told the "
        "mission's (REQi) and judges the tour by it"
    ]
    # Asked again before the retry (same answer, no second warning); the radio got the
    # mission's 15 bit for n3 (radio node 2, REQ3), and the trial was learned.
    assert vehicle.discoveries == 2 and recs[0].attempts == 2
    assert vehicle.radio_params["REQ3"] == 15.0
    assert recs[0].setup["radio_params"]["REQ3"] == 15.0


# -- the silent discovery is paid once per session ---------------------------------------------
def test_no_node_info_is_asked_once_per_session(
    tmp_path: Path, reversed_mission, world, caplog: pytest.LogCaptureFixture
) -> None:
    vehicle = LabVehicle(
        world,
        reversed_mission,
        seed=5,
        speaks_node_info=False,
        faults={(0, 1): "follow", (1, 1): "report"},
    )
    _, daemon = _daemon(tmp_path / "run", reversed_mission, vehicle, trials=2)
    with caplog.at_level(logging.WARNING):
        recs = daemon.run(FRESH)
    assert vehicle.discoveries == 1 and [r.attempts for r in recs] == [2, 2]
    assert sum("FERRY_NODE_INFO" in r.getMessage() for r in caplog.records) == 1
    assert all(r.setup["nodes"]["by_id"] is False for r in recs)


def test_a_vehicle_that_answered_is_asked_again_before_each_retry(
    tmp_path: Path, reversed_mission, world
) -> None:
    vehicle = LabVehicle(
        world, reversed_mission, seed=5, faults={(0, 1): "follow", (1, 1): "report"}
    )
    _, daemon = _daemon(tmp_path / "run", reversed_mission, vehicle, trials=2)
    daemon.run(FRESH)
    assert vehicle.discoveries == 3  # session start + one per retry


# -- the fresh run's folder ---------------------------------------------------------------------
def test_a_discarded_fresh_run_keeps_what_was_there(tmp_path: Path, reversed_mission) -> None:
    out = tmp_path / "out"
    out.mkdir()
    (out / "notes.txt").write_text("mine\n")
    new = _NewRun(RunStore(out), mission=reversed_mission, command=["t"], seeds={"gcs": 1})
    (out / "traffic.tlog").write_bytes(b"\0" * 8)  # what a session leaves
    (out / "sitl.log").write_text("x\n")
    new.discard()
    assert sorted(p.name for p in out.iterdir()) == ["notes.txt"]
    # A folder the session made goes altogether; once created, nothing is removed.
    fresh = _NewRun(
        RunStore(tmp_path / "new"), mission=reversed_mission, command=["t"], seeds={"gcs": 1}
    )
    assert (tmp_path / "new").is_dir()
    fresh.discard()
    assert not (tmp_path / "new").exists()
    kept = _NewRun(
        RunStore(tmp_path / "kept"), mission=reversed_mission, command=["t"], seeds={"gcs": 1}
    )
    kept.create(None)
    kept.discard()
    assert sorted(p.name for p in (tmp_path / "kept").iterdir()) == [
        "command.txt",
        "mission.yaml",
        "seeds.json",
    ]


def test_a_folder_holding_a_run_is_refused_before_any_link(
    tmp_path: Path, reversed_mission
) -> None:
    RunStore(tmp_path / "run").create(mission=reversed_mission, command=["t"], seeds={"gcs": 1})
    with pytest.raises(ConfigError, match=r"run folder already holds a run \(use --resume\)$"):
        _NewRun(
            RunStore(tmp_path / "run"), mission=reversed_mission, command=["t"], seeds={"gcs": 1}
        )


def test_a_conflicting_duplicate_of_the_attempt_is_refused_even_after_assembly() -> None:
    link = ListenerLink()
    check = ReportComponents(VehicleClient(link))  # type: ignore[arg-type]
    nodes = NodeMap(components=(25, 26), radio_index=(0, 1), by_id=True)
    honest = _node(7, 0, 25)
    link.deliver(honest)
    link.deliver(honest)  # a re-send, bit for bit
    # An earlier attempt's record (another nonce) with other values is not this attempt's.
    link.deliver(dataclasses.replace(honest, nonce=5, energy_j=9.0))
    check.check(7, nodes, ("a", "b"), nonce=0)
    link.deliver(dataclasses.replace(honest, energy_j=2.0))
    with pytest.raises(
        LinkError,
        match=r"^tour report: two different FERRY_TOUR_NODE 0 records "
        r"for one attempt \(conflicting duplicate\): refused$",
    ):
        check.check(7, nodes, ("a", "b"), nonce=0)
    check.check(7, nodes, ("a", "b"), nonce=5)  # the other attempt's records agree
