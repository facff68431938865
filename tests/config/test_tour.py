"""``ferry-gcs tour``: one in-process tour of a shipped mission, and the bridge's mappings."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from ferry_gcs import cli as gcs_cli
from ferry_gcs.config import load_mission
from ferry_gcs.errors import ConfigError
from ferry_gcs.experiments import bridge
from ferry_gcs.learning.trial import PowerParams, Proposal
from sitl_sim.core.spec import NodeTruth, World
from sitl_sim.core.tour import ServiceMode
from sitl_sim.worldfile import load_world

MISSIONS = Path(__file__).resolve().parents[2] / "missions"


def _tour(folder: str, algorithm: str, capsys: pytest.CaptureFixture[str]) -> dict:
    d = MISSIONS / folder
    argv = ["tour", str(d / "world.yaml"), str(d / "mission.yaml"), "--algorithm", algorithm,
            "--seed", "3", "--json"]  # fmt: skip
    assert gcs_cli.main(argv) == 0
    out = capsys.readouterr().out
    assert out.count("\n") == 1
    return json.loads(out)


def test_single_node_reference_and_half_power(capsys: pytest.CaptureFixture[str]) -> None:
    ref = _tour("single_node", "reference", capsys)
    half = _tour("single_node", "half-power", capsys)
    for s in (ref, half):
        keys = {"length_m", "duration_s", "d_max_m", "reference_length_m", "failsafe", "nodes"}
        assert keys <= set(s)
        assert [n["id"] for n in s["nodes"]] == ["n1"]
        node = s["nodes"][0]
        assert node["req_bits"] == 20.0 and node["delivered_bits"] >= node["req_bits"]
        assert s["failsafe"] is False and s["aborted"] is False
        # Paper scale v = 1 m/s: duration equals length; a -> c is 40 m straight at least.
        assert s["duration_s"] == pytest.approx(s["length_m"]) and s["length_m"] > 40.0
        assert s["d_max_m"] == pytest.approx(2.0 * s["reference_length_m"])
    assert ref["length_m"] == ref["reference_length_m"]
    # docs/MODEL.md: Reference ~4700 J over ~58 m; Half-power ~0.68 of it for ~+10 % length.
    assert 3000.0 < ref["nodes"][0]["energy_j"] < 7000.0
    assert 50.0 < ref["length_m"] < 70.0
    assert half["nodes"][0]["energy_j"] < 0.8 * ref["nodes"][0]["energy_j"]
    assert half["length_m"] >= ref["length_m"]


def test_field_scale_takes_minutes_and_half_power_saves(capsys: pytest.CaptureFixture[str]) -> None:
    ref = _tour("field_scale", "reference", capsys)
    half = _tour("field_scale", "half-power", capsys)
    assert 120.0 < ref["duration_s"] < 360.0  # "a few minutes"
    assert ref["duration_s"] == pytest.approx(ref["length_m"] / 18.0)
    assert half["nodes"][0]["energy_j"] < 0.9 * ref["nodes"][0]["energy_j"]
    assert half["length_m"] < half["d_max_m"] and not half["failsafe"]
    assert ref["nodes"][0]["delivered_bits"] >= 2.0e8


def test_human_table(capsys: pytest.CaptureFixture[str]) -> None:
    d = MISSIONS / "single_node"
    assert gcs_cli.main(["tour", str(d / "world.yaml"), str(d / "mission.yaml"),
                         "--algorithm", "reference"]) == 0  # fmt: skip
    out = capsys.readouterr().out
    assert "length" in out and "n1" in out and not out.lstrip().startswith("{")


def test_bridge_maps_mission_order_to_world_order() -> None:
    mission = load_mission(MISSIONS / "five_node" / "mission.yaml")
    world = load_world(MISSIONS / "five_node" / "world.yaml").world
    # Reverse the world's node list: mission node j is now world node 4 - j.
    flipped = World(name="flipped", radio=world.radio, aircraft=world.aircraft,
                    nodes=world.nodes[::-1], start_m=world.start_m, end_m=world.end_m)  # fmt: skip
    assert list(bridge.world_index(mission, flipped)) == [4, 3, 2, 1, 0]
    power = tuple(
        PowerParams(p_target_frac=0.1 * (j + 1), rt_db=float(j), sigma_frac=0.2, phi_per_db=1.0)
        for j in range(5)
    )
    waypoints = tuple(mission.nodes[i].assumed_position_m for i in mission.tour_order)
    plan = bridge.plan_from_proposal(
        mission, flipped, Proposal(waypoints_m=waypoints, power=power), d_max_m=600.0
    )
    assert list(plan.served_node) == [4 - i for i in mission.tour_order]
    np.testing.assert_allclose(plan.p_target_frac, [0.5, 0.4, 0.3, 0.2, 0.1])
    np.testing.assert_allclose(plan.rt_db, [4.0, 3.0, 2.0, 1.0, 0.0])
    assert plan.mode is ServiceMode.LEARNING and plan.d_max_m == 600.0
    assert plan.d_hardmax_m == math.inf
    ref_plan = bridge.reference_plan(mission, flipped)
    out = bridge.fly_plan(flipped, ref_plan, rng=np.random.default_rng(0))
    report = bridge.report_from_outcome(out, mission, 7, world=flipped)
    assert report.tour_id == 7
    assert [n.req_bits for n in report.nodes] == [n.req_bits for n in mission.nodes]
    assert [n.energy_j for n in report.nodes] == [float(e) for e in out.energy_j[::-1]]


def test_bridge_clamps_waypoints_into_the_geofence() -> None:
    mission = load_mission(MISSIONS / "field_scale" / "mission.yaml")
    world = load_world(MISSIONS / "field_scale" / "world.yaml").world
    power = (PowerParams(p_target_frac=1.0, rt_db=-30.0, sigma_frac=0.2),)
    far = Proposal(waypoints_m=((0.0, 900.0),), power=power)
    plan = bridge.plan_from_proposal(mission, world, far, d_max_m=7000.0)
    # The polygon's top edge is y = 400 (inside the 600 m radius), so (0, 900) -> (0, 400).
    np.testing.assert_allclose(plan.waypoints_m, [[0.0, 400.0]])


def test_mission_node_missing_from_world_is_a_config_error() -> None:
    mission = load_mission(MISSIONS / "single_node" / "mission.yaml")
    other = World(nodes=(NodeTruth(id="x", position_m=(0.0, 0.0), dipole=(0.0, 0.0, 1.0),
                                   req_bits=1.0),))  # fmt: skip
    with pytest.raises(ConfigError, match="node ids not in world: n1"):
        bridge.world_index(mission, other)
