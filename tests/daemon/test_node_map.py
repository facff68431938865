"""Mission nodes go to node components by id: the map, the pushed params, the report, the daemon.

The five-node world lists n1..n5 (components 25..29); the missions here list them REVERSED
(n5..n1), so a positional map would send n5's policy to n1 and credit n1's energy to n5.
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np
import pytest

from ferry_gcs.config import load_mission
from ferry_gcs.config.problem import problem_info
from ferry_gcs.daemon.service import DaemonSettings, LearningDaemon
from ferry_gcs.daemon.store import ResumePoint, RunStore
from ferry_gcs.daemon.tour_setup import NodeMap, map_nodes, tour_setup
from ferry_gcs.errors import NodeMapError
from ferry_gcs.experiments.bridge import fly_plan, plan_from_proposal, reference_plan
from ferry_gcs.learning import make_agent
from ferry_gcs.learning.trial import NodeReport, PowerParams, Proposal, TourReport
from ferry_gcs.mavlink.nodes import NodeDirectory, NodeInfo
from sitl_sim.worldfile import load_world
from tests.daemon.lab_vehicle import LabVehicle
from tests.daemon.node_missions import FIVE_NODE, five_node_mission

REVERSED = (4, 3, 2, 1, 0)
FRESH = ResumePoint(trials=(), checkpoint=None, reference=None)


@pytest.fixture(scope="module")
def world():
    return load_world(FIVE_NODE / "world.yaml").world


@pytest.fixture
def reversed_mission(tmp_path: Path):
    return load_mission(five_node_mission(tmp_path, REVERSED))


def directory(
    ids: tuple[str, ...], *, count: int | None = None, components: tuple[int, ...] | None = None
) -> NodeDirectory:
    comps = components or tuple(25 + j for j in range(len(ids)))
    return NodeDirectory(
        nodes=tuple(
            NodeInfo(node_id=i, component=c, node_index=j, req_bits=1.0)
            for j, (i, c) in enumerate(zip(ids, comps, strict=True))
        ),
        node_count=len(ids) if count is None else count,
    )


WORLD_IDS = ("n1", "n2", "n3", "n4", "n5")


def test_reversed_mission_maps_to_reversed_components(reversed_mission) -> None:
    nodes = map_nodes(reversed_mission, directory(WORLD_IDS), where="m.yaml")
    assert nodes == NodeMap(
        components=(29, 28, 27, 26, 25), radio_index=(4, 3, 2, 1, 0), by_id=True
    )


def test_setup_addresses_each_policy_serve_and_req_by_the_map(reversed_mission) -> None:
    m = reversed_mission
    nodes = map_nodes(m, directory(WORLD_IDS), where="m.yaml")
    # Mission node j (n5..n1) gets P_TARGET 0.1 * (j + 1): n5 -> 0.1, ..., n1 -> 0.5.
    power = tuple(
        PowerParams(p_target_frac=0.1 * (j + 1), rt_db=-10.0, sigma_frac=0.0) for j in range(5)
    )
    proposal = Proposal(
        waypoints_m=tuple(m.nodes[i].assumed_position_m for i in m.tour_order),
        power=power,
        learning_autopilot=True,
    )
    setup = tour_setup(m, proposal, tour_id=7, d_max_m=100.0, nodes=nodes)
    assert {c: round(v["P_TARGET"], 9) for c, v in setup.node_params.items()} == {
        29: 0.1,
        28: 0.2,
        27: 0.3,
        26: 0.4,
        25: 0.5,
    }
    # SERVEk is the RADIO index of the k-th visited mission node; REQi the radio node i-1's
    # requirement: n1 29, n2 29, n3 14, n4 19, n5 21 (world.yaml), REQ1 first.
    assert [setup.radio_params[f"SERVE{k + 1}"] for k in range(5)] == [
        float(4 - j) for j in m.tour_order
    ]
    reqs = [(k, v) for k, v in setup.radio_params.items() if k.startswith("REQ")]
    assert reqs == [("REQ1", 29.0), ("REQ2", 29.0), ("REQ3", 14.0), ("REQ4", 19.0), ("REQ5", 21.0)]
    assert setup.as_dict()["nodes"]["nodes"][0] == {"id": "n5", "component": 29, "radio_index": 4}


def test_positional_map_is_the_old_contract(reversed_mission) -> None:
    m = reversed_mission
    setup = tour_setup(
        m,
        Proposal(
            waypoints_m=tuple(m.nodes[i].assumed_position_m for i in m.tour_order),
            power=(PowerParams(p_target_frac=1.0, rt_db=-40.0, sigma_frac=0.0),) * 5,
            learning_autopilot=False,
        ),
        tour_id=1,
        d_max_m=None,
    )
    assert list(setup.node_params) == [25, 26, 27, 28, 29] and not setup.nodes.by_id
    assert [setup.radio_params[f"REQ{j + 1}"] for j in range(5)] == [21.0, 19.0, 14.0, 29.0, 29.0]


def test_report_is_read_in_mission_order() -> None:
    nodes = NodeMap(components=(27, 25, 26), radio_index=(2, 0, 1), by_id=True)
    radio = TourReport(
        tour_id=3,
        length_m=10.0,
        duration_s=10.0,
        failsafe=False,
        nodes=tuple(
            NodeReport(energy_j=float(e), delivered_bits=1.0, req_bits=1.0, eligibility=(0.0, 0.0))
            for e in (100, 200, 300)
        ),
    )
    assert [n.energy_j for n in nodes.in_mission_order(radio).nodes] == [300.0, 100.0, 200.0]
    with pytest.raises(ValueError, match="the report has 2 nodes, the mission 3"):
        nodes.in_mission_order(
            TourReport(
                tour_id=3, length_m=1.0, duration_s=1.0, failsafe=False, nodes=radio.nodes[:2]
            )
        )


def test_a_mission_node_without_a_component_is_named(reversed_mission) -> None:
    with pytest.raises(
        NodeMapError,
        match=(
            r"^m.yaml: nodes\[2\].id: 'n3' has no node component on the vehicle \(the "
            r"vehicle's nodes: n1 \(component 25\), n2 \(component 26\), n4 \(component 27\), "
            r"n5 \(component 28\)\)$"
        ),
    ):
        map_nodes(reversed_mission, directory(("n1", "n2", "n4", "n5")), where="m.yaml")


def test_silent_components_are_mentioned(reversed_mission) -> None:
    partial = NodeDirectory(
        nodes=directory(WORLD_IDS).nodes[:3] + directory(WORLD_IDS).nodes[4:], node_count=5
    )
    with pytest.raises(
        NodeMapError,
        match=r"nodes\[1\].id: 'n4' has no node component .*; "
        r"radio node indices 3 did not answer\)$",
    ):
        map_nodes(reversed_mission, partial, where="m.yaml")


def test_duplicate_ids_on_the_vehicle_are_named(reversed_mission) -> None:
    with pytest.raises(
        NodeMapError,
        match=r"^m.yaml: nodes: node id 'n2' is reported by two "
        r"node components \(26 and 28\)$",
    ):
        map_nodes(reversed_mission, directory(("n1", "n2", "n3", "n2", "n5")), where="m.yaml")


def test_a_vehicle_node_the_mission_omits_is_named(tmp_path: Path) -> None:
    four = load_mission(five_node_mission(tmp_path, (4, 3, 1, 0)))  # no n3
    with pytest.raises(
        NodeMapError,
        match=r"^m.yaml: nodes: the vehicle's node 'n3' \(component "
        r"27\) is not in the mission; list every node",
    ):
        map_nodes(four, directory(WORLD_IDS), where="m.yaml")


def _daemon(tmp_path: Path, mission, vehicle, *, trials: int, max_attempts: int = 3):
    store = RunStore(tmp_path / "run")
    store.create(
        mission=mission, command=["test"], seeds={"gcs": 5, "sitl": 5, "algorithm": "pgrl"}
    )
    return store, LearningDaemon(
        mission,
        store,
        vehicle,
        DaemonSettings(algorithm="pgrl", trials=trials, seed=5, max_attempts=max_attempts),
        mission_file="reversed.yaml",
    )


def test_daemon_on_a_reversed_mission_flies_what_the_lab_flies(
    tmp_path: Path, reversed_mission, world
) -> None:
    m = reversed_mission
    vehicle = LabVehicle(world, m, seed=5)
    _store, daemon = _daemon(tmp_path, m, vehicle, trials=3)
    recs = daemon.run(FRESH)
    assert vehicle.discoveries == 1
    # The oracle: the same proposals flown in-process, nodes matched by id (bridge.world_index).
    ref = fly_plan(world, reference_plan(m, world), rng=np.random.default_rng(0))
    agent = make_agent("pgrl", m.learner, seed=5)
    agent.start_run(
        problem_info(
            m,
            d_max_m=m.reference_factor * ref.length_m,
            reference_energy_j=float(np.sum(ref.energy_j)),
        )
    )
    for rec in recs:
        plan = plan_from_proposal(m, world, agent.propose(), d_max_m=daemon.d_max_m)
        out = fly_plan(world, plan, rng=np.random.default_rng([5, rec.tour_id]))
        # Mission node j is world node 4 - j. Within the degE7 (~1 cm) and REAL32 rounding of
        # what the daemon pushed (measured: < 3e-4 relative); any two nodes' energies differ
        # by more than twice that tolerance of the largest, so a wrong attribution (two nodes
        # swapped) cannot pass.
        rtol = 2e-3
        logged = np.array([n.energy_j for n in rec.report.nodes])
        truth = out.energy_j[::-1]
        np.testing.assert_allclose(logged, truth, rtol=rtol)
        assert np.min(
            np.abs(np.subtract.outer(truth, truth))[~np.eye(5, dtype=bool)]
        ) > 2 * rtol * np.max(truth)
        assert rec.setup["nodes"]["by_id"] is True
        # Learn from what the daemon learned from, so the next proposals stay the daemon's.
        agent.observe(rec.report)


def test_fallback_to_positions_warns_once(
    tmp_path: Path, reversed_mission, world, caplog: pytest.LogCaptureFixture
) -> None:
    vehicle = LabVehicle(world, reversed_mission, seed=5, speaks_node_info=False)
    _store, daemon = _daemon(tmp_path, reversed_mission, vehicle, trials=1)
    with caplog.at_level(logging.WARNING):
        recs = daemon.run(FRESH)
    warnings = [r.getMessage() for r in caplog.records if "FERRY_NODE_INFO" in r.getMessage()]
    assert warnings == [
        "the vehicle's nodes do not report their ids (no FERRY_NODE_INFO): "
        "mission node j goes to component 25 + j, so the mission must list the "
        "nodes in the world's order"
    ]
    assert recs[0].setup["nodes"]["by_id"] is False
    assert list(recs[0].setup["node_params"]) == ["25", "26", "27", "28", "29"]


def test_nodes_are_discovered_again_after_a_failed_attempt(
    tmp_path: Path, reversed_mission, world
) -> None:
    vehicle = LabVehicle(world, reversed_mission, seed=5, faults={(0, 1): "follow"})
    _store, daemon = _daemon(tmp_path, reversed_mission, vehicle, trials=2)
    recs = daemon.run(FRESH)
    # Session start, then once before the retry of tour 0.
    assert vehicle.discoveries == 2 and [r.attempts for r in recs] == [2, 1]


def test_a_mismatch_is_a_config_error_before_anything_flies(tmp_path: Path, world) -> None:
    four = load_mission(five_node_mission(tmp_path, (4, 3, 1, 0)))
    vehicle = LabVehicle(world, four, seed=5)
    store, daemon = _daemon(tmp_path, four, vehicle, trials=1)
    with pytest.raises(NodeMapError, match=r"^reversed.yaml: nodes: the vehicle's node 'n3'"):
        daemon.run(FRESH)
    assert vehicle.flown == [] and store.trials() == []
