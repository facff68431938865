"""Every shipped mission and world validates, and each mission matches its world."""

from __future__ import annotations

from pathlib import Path

import pytest

from ferry_gcs import cli as gcs_cli
from ferry_gcs.config import load_mission
from sitl_sim.worldfile import load_world

MISSIONS = Path(__file__).resolve().parents[2] / "missions"
FOLDERS = sorted(p for p in MISSIONS.iterdir() if (p / "mission.yaml").is_file())


def test_the_three_missions_are_there() -> None:
    assert {p.name for p in FOLDERS} >= {"single_node", "five_node", "field_scale"}


@pytest.mark.parametrize("folder", FOLDERS, ids=[p.name for p in FOLDERS])
def test_validates(folder: Path, capsys: pytest.CaptureFixture[str]) -> None:
    files = [folder / "mission.yaml", folder / "world.yaml"]
    assert gcs_cli.main(["validate", *map(str, files)]) == 0
    assert capsys.readouterr().out.splitlines() == [f"{f}: ok" for f in files]
    mission, world = load_mission(files[0]), load_world(files[1])
    assert mission.world_path == files[1].resolve()
    assert mission.origin.lat_deg == world.origin.lat_deg
    assert mission.start_m == world.world.start_m and mission.end_m == world.world.end_m
    assert mission.altitude_m == world.world.aircraft.altitude_m
    assert mission.loiter_radius_m == pytest.approx(world.world.aircraft.turn_radius_m, rel=1e-4)


def test_field_scale_is_the_single_node_problem_times_18() -> None:
    paper = load_world(MISSIONS / "single_node" / "world.yaml").world
    field = load_world(MISSIONS / "field_scale" / "world.yaml").world
    k = 18.0
    assert field.aircraft.turn_radius_m == pytest.approx(k * paper.aircraft.turn_radius_m)
    assert field.start_m == (k * paper.start_m[0], 0.0) and field.end_m == (k * paper.end_m[0], 0.0)
    # The node position is x18 rounded to 1 mm; the dipole is the same.
    assert field.nodes[0].position_m == pytest.approx(
        tuple(k * x for x in paper.nodes[0].position_m), abs=1e-3
    )
    assert field.nodes[0].dipole == paper.nodes[0].dipole
