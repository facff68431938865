"""The lab's translation layer between a mission (what the GCS knows) and a world (the truth).

The only GCS module besides the rest of ``ferry_gcs.experiments`` that imports ``sitl_sim``.
Mission node order <-> world node index goes by node id.
"""

from __future__ import annotations

from pathlib import Path

from ferry_gcs.config import MissionSpec, check_nodes_in_world, load_mission
from ferry_gcs.errors import ConfigError
from sitl_sim import SimInputError
from sitl_sim.worldfile import LoadedWorld, load_world

__all__ = ["load_pair", "load_world_file"]


def load_world_file(path: str | Path) -> LoadedWorld:
    """``sitl_sim.worldfile.load_world`` with its one-line error re-raised as ``ConfigError``."""
    try:
        return load_world(path)
    except SimInputError as exc:
        raise ConfigError(str(exc)) from None


def load_pair(world_path: str | Path, mission_path: str | Path) -> tuple[LoadedWorld, MissionSpec]:
    """Load a world and a mission and check that every mission node id is in the world."""
    loaded = load_world_file(world_path)
    mission = load_mission(mission_path)
    check_nodes_in_world(mission, [n.id for n in loaded.world.nodes], mission_file=mission_path)
    return loaded, mission
