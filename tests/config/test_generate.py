"""``ferry-sitl generate``: deterministic bytes, a matching mission, both files valid."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from ferry_gcs import cli as gcs_cli
from ferry_gcs.config import load_mission
from sitl_sim import cli as sitl_cli
from sitl_sim.core.problems import generate_problem
from sitl_sim.worldfile import load_world


@pytest.mark.parametrize("preset", ["single-node", "five-node"])
def test_same_seed_same_bytes(
    preset: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    for name, seed in (("a", 9), ("b", 9), ("c", 10)):
        assert sitl_cli.main(["generate", "--preset", preset, "--seed", str(seed),
                              "--out", str(tmp_path / name)]) == 0  # fmt: skip
    capsys.readouterr()
    for f in ("world.yaml", "mission.yaml"):
        assert (tmp_path / "a" / f).read_bytes() == (tmp_path / "b" / f).read_bytes()
    other = (tmp_path / "c" / "world.yaml").read_bytes()
    assert (tmp_path / "a" / "world.yaml").read_bytes() != other


def test_files_match_the_preset_and_each_other(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "five"
    argv = ["generate", "--preset", "five-node", "--seed", "3", "--out", str(out)]
    assert sitl_cli.main(argv) == 0
    printed = capsys.readouterr().out.splitlines()
    assert printed == [str(out / "world.yaml"), str(out / "mission.yaml")]
    problem = generate_problem("five-node", rng=np.random.default_rng(3))
    world = load_world(out / "world.yaml").world
    mission = load_mission(out / "mission.yaml")
    assert world == problem.world
    assert mission.world_path == (out / "world.yaml").resolve()
    assert mission.node_ids == tuple(n.id for n in world.nodes)
    assert tuple(n.assumed_position_m for n in mission.nodes) == problem.assumed_positions_m
    assert tuple(n.req_bits for n in mission.nodes) == problem.req_bits
    assert mission.order == "nearest" and mission.reference_factor == 2.0
    assert mission.loiter_radius_m == world.aircraft.turn_radius_m
    assert gcs_cli.main(["validate", str(out / "world.yaml"), str(out / "mission.yaml")]) == 0
