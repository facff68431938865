"""``ferry-gcs validate FILE...``: check mission and world files, report every bad one."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from ferry_gcs.config import check_nodes_in_world, load_mission
from ferry_gcs.config.home import home_problem
from ferry_gcs.errors import ConfigError
from ferry_gcs.experiments.bridge import load_world_file  # the lab: may read sitl_sim's worlds
from ferry_yaml.fields import FieldError, read_yaml_mapping

__all__ = ["HELP", "add_arguments", "file_kind", "main", "validate_file"]

HELP = "check mission and world YAML files (told apart by content); exit 2 if any is bad"

# Keys only a world file has; a mission names nodes by assumed_position_m instead.
_WORLD_KEYS = frozenset({"radio", "aircraft", "noise_sources"})
_WORLD_NODE_KEYS = frozenset({"position_m", "dipole"})


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Flags of ``ferry-gcs validate``."""
    parser.add_argument("files", nargs="+", type=Path, metavar="FILE", help="mission or world")
    parser.add_argument(
        "--world",
        type=Path,
        default=None,
        metavar="WORLD",
        help="check each mission against this world too (node ids, and its "
        "origin near the world's: where the vehicle will be)",
    )


def main(args: argparse.Namespace) -> int:
    """Print ``FILE: ok`` per good file, one error line per bad file; 2 if any was bad."""
    bad = 0
    for path in args.files:
        try:
            validate_file(path, world=args.world)
        except ConfigError as exc:
            print(f"ferry-gcs: error: {exc}", file=sys.stderr)
            bad += 1
        else:
            print(f"{path}: ok")
    return 2 if bad else 0


def validate_file(path: Path, *, world: Path | None = None) -> str:
    """Check one file; return ``"mission"`` or ``"world"``, raise ``ConfigError`` if bad.

    A mission that names a world file (or is given ``world``) is checked against it too:
    its node ids must exist there, and its origin must be near the world's (``config.home``:
    the vehicle flies where the world is). Worlds are read by the simulator's own loader,
    through the lab's bridge.
    """
    try:
        kind = file_kind(read_yaml_mapping(path))
    except FieldError as exc:
        raise ConfigError(f"{path}: {exc.path}: {exc.problem}") from None
    if kind == "world":
        load_world_file(path)
        return kind
    mission = load_mission(path)
    for world_path in dict.fromkeys(p for p in (mission.world_path, world) if p is not None):
        loaded = load_world_file(world_path)
        check_nodes_in_world(mission, [n.id for n in loaded.world.nodes], mission_file=path)
        problem = home_problem(
            mission,
            loaded.origin.lat_deg,
            loaded.origin.lon_deg,
            where=str(path),
            whose=f"the world's origin ({world_path})",
        )
        if problem is not None:
            raise ConfigError(problem)
    return kind


def file_kind(data: dict[str, Any]) -> str:
    """``"world"`` if the mapping has a world-only key or a node with a true position."""
    if _WORLD_KEYS & set(data):
        return "world"
    nodes = data.get("nodes")
    if isinstance(nodes, list) and any(
        isinstance(n, dict) and _WORLD_NODE_KEYS & set(n) for n in nodes
    ):
        return "world"
    return "mission"
