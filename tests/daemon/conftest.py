"""Shared fixtures of the daemon tests: the shipped single-node mission and world, a run helper."""

from __future__ import annotations

from pathlib import Path

import pytest

from ferry_gcs.config import MissionSpec, load_mission
from sitl_sim.core.spec import World
from sitl_sim.worldfile import load_world

ROOT = Path(__file__).resolve().parents[2]
MISSION_PATH = ROOT / "missions" / "single_node" / "mission.yaml"
WORLD_PATH = ROOT / "missions" / "single_node" / "world.yaml"


@pytest.fixture(scope="session")
def mission() -> MissionSpec:
    return load_mission(MISSION_PATH)


@pytest.fixture(scope="session")
def world() -> World:
    return load_world(WORLD_PATH).world
