"""Shared fixtures of the daemon tests: the shipped single-node mission and world, a run's time
per trial (the yardstick of ``tests/patience.py`` for runs)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import pytest

from ferry_gcs.config import MissionSpec, load_mission
from ferry_gcs.daemon.records import TrialRecord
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


def trial_time_s(trials: Sequence[TrialRecord]) -> float:
    """A finished run's wall time per trial, from its first trial's start to its last one's end
    [s]: the yardstick for how long later runs on this machine may take."""
    return (trials[-1].wall_s[1] - trials[0].wall_s[0]) / len(trials)
