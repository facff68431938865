"""``ferry-gcs tour WORLD MISSION``: fly one tour in-process (no MAVLink) and report it."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import numpy as np

from ferry_gcs.errors import ConfigError
from ferry_gcs.experiments import bridge

__all__ = ["ALGORITHMS", "HELP", "add_arguments", "fly_one", "main"]

HELP = "fly one tour of MISSION over WORLD in-process (reference or half-power) and report it"
ALGORITHMS = ("reference", "half-power")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Flags of ``ferry-gcs tour``."""
    parser.add_argument("world", type=Path, metavar="WORLD", help="world file (the truth)")
    parser.add_argument("mission", type=Path, metavar="MISSION", help="mission file")
    parser.add_argument("--algorithm", required=True, choices=ALGORITHMS)
    parser.add_argument("--seed", type=int, default=0, help="seed of the tour's rng (default 0)")
    parser.add_argument("--json", action="store_true", help="print one JSON object")


def main(args: argparse.Namespace) -> int:
    """Fly, then print the summary (JSON or a short table)."""
    if args.seed < 0:
        raise ConfigError(f"--seed: must be >= 0, got {args.seed}")
    summary = fly_one(args.world, args.mission, algorithm=args.algorithm, seed=args.seed)
    print(json.dumps(summary, indent=None) if args.json else _table(summary))
    return 0


def fly_one(world_path: Path, mission_path: Path, *, algorithm: str, seed: int) -> dict[str, Any]:
    """Fly one tour and return its summary as plain JSON-able values.

    d_max comes from the mission (or reference_factor × a Reference tour, flown first). The
    tour itself draws from ``default_rng(seed)``.
    """
    _check_not_swapped(world_path, mission_path)
    loaded, mission = bridge.load_pair(world_path, mission_path)
    world = loaded.world
    ref_length_m = bridge.reference_length_m(mission, world)
    d_max_m = mission.d_max_m
    if d_max_m is None:
        assert mission.reference_factor is not None
        d_max_m = mission.reference_factor * ref_length_m
    if algorithm == "reference":
        proposal = bridge.reference_proposal(mission)
    else:
        proposal = bridge.half_power_proposal(mission)
    plan = bridge.plan_from_proposal(mission, world, proposal, d_max_m=d_max_m)
    outcome = bridge.fly_plan(world, plan, rng=np.random.default_rng(seed))
    report = bridge.report_from_outcome(outcome, mission, 0, world=world)
    nodes = [
        {"id": node_id, "energy_j": n.energy_j, "delivered_bits": n.delivered_bits,
         "req_bits": n.req_bits}
        for node_id, n in zip(mission.node_ids, report.nodes, strict=True)
    ]  # fmt: skip
    return {
        "mission": mission.name,
        "world": world.name,
        "algorithm": algorithm,
        "seed": seed,
        "length_m": report.length_m,
        "duration_s": report.duration_s,
        "steps": outcome.steps,
        "d_max_m": d_max_m,
        "reference_length_m": ref_length_m,
        "energy_j": sum(n["energy_j"] for n in nodes),
        "failsafe": report.failsafe,
        "aborted": report.aborted,
        "nodes": nodes,
    }


def _check_not_swapped(world_path: Path, mission_path: Path) -> None:
    """A hint instead of an unknown-key error when WORLD and MISSION come the wrong way round."""
    from ferry_gcs.commands.validate import file_kind
    from ferry_yaml.fields import FieldError, read_yaml_mapping

    try:
        kinds = [file_kind(read_yaml_mapping(p)) for p in (world_path, mission_path)]
    except (FieldError, OSError):
        return  # the loaders below name the problem
    if kinds == ["mission", "world"]:
        raise ConfigError(
            f"{world_path}: is a mission and {mission_path} a world: the "
            "arguments are swapped (ferry-gcs tour WORLD MISSION)"
        )


def _table(s: dict[str, Any]) -> str:
    lines = [
        f"{s['mission']} over {s['world']}: {s['algorithm']}, seed {s['seed']}",
        f"  length   {s['length_m']:10.2f} m   (Reference {s['reference_length_m']:.2f} m,"
        f" d_max {s['d_max_m']:.2f} m)",
        f"  duration {s['duration_s']:10.2f} s   ({s['steps']} steps)",
        f"  energy   {s['energy_j']:10.2f} J   failsafe {s['failsafe']}  aborted {s['aborted']}",
        f"  {'node':<8}{'energy_j':>12}{'delivered':>12}{'req_bits':>12}",
    ]
    lines += [
        f"  {n['id']:<8}{n['energy_j']:12.6g}{n['delivered_bits']:12.6g}{n['req_bits']:12.6g}"
        for n in s["nodes"]
    ]
    return "\n".join(lines)
