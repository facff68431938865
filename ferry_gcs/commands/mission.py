"""``ferry-gcs mission upload|download|clear MISSION --connect URL``: a mission's tour on a vehicle.

``upload`` sends the mission's nominal tour (each loiter at its node's assumed position, in the
mission's tour order), or with ``--from RUN_DIR`` the run's latest learned tour (θ_w after its
last trial, clamped into the geofence), and verifies it by read-back; ``download`` reads the
vehicle's mission and decodes it as a tour about the mission's origin; ``clear`` empties it.
Only the mission is touched: the ferry radio's SERVEk/REQk params are the daemon's business.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from ferry_gcs.commands.run import add_baud, check_baud
from ferry_gcs.config import MissionSpec, load_mission
from ferry_gcs.daemon.export import learned_tour
from ferry_gcs.daemon.store import RunStore
from ferry_gcs.daemon.tour_setup import mission_tour
from ferry_gcs.errors import ConfigError
from ferry_gcs.mavlink.codec import MissionTour, items_to_tour, tour_to_items
from ferry_gcs.mavlink.flavour import Flavour
from ferry_gcs.mavlink.link import MavLink, read_signing_key
from ferry_gcs.mavlink.messages import MissionItemInt, wire_fields
from ferry_gcs.mavlink.vehicle import VehicleClient

__all__ = ["HELP", "add_arguments", "main", "nominal_tour", "tour_to_upload"]

HELP = "upload (verified), download or clear a mission's tour on a vehicle"
DEFAULT_CONNECT = "udpin:127.0.0.1:14550"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Flags of ``ferry-gcs mission``."""
    parser.add_argument("action", choices=("upload", "download", "clear"))
    parser.add_argument("mission", type=Path, help="mission.yaml (origin, a, c, nodes)")
    parser.add_argument(
        "--connect",
        default=DEFAULT_CONNECT,
        metavar="URL",
        help=f"autopilot link (pymavlink URL; default {DEFAULT_CONNECT})",
    )
    parser.add_argument("--signing-key-file", type=Path, help="MAVLink 2 signing key (64 hex)")
    parser.add_argument(
        "--timeout",
        type=float,
        default=20.0,
        metavar="S",
        help="wait this long for the vehicle's HEARTBEAT [s]",
    )
    parser.add_argument(
        "--from",
        dest="from_run",
        type=Path,
        metavar="RUN_DIR",
        help="upload: the latest learned tour of this `ferry-gcs run` folder "
        "instead of the mission's nominal one",
    )
    parser.add_argument("--json", action="store_true", help="machine-readable output")
    add_baud(parser)


def nominal_tour(mission: MissionSpec) -> MissionTour:
    """The mission's tour before any learning: loiters at the assumed node positions."""
    waypoints_m = tuple(mission.nodes[j].assumed_position_m for j in mission.tour_order)
    return mission_tour(mission, waypoints_m)


def _tour_dict(tour: MissionTour) -> dict[str, object]:
    return {
        "start_m": list(tour.start_m),
        "waypoints_m": [list(w) for w in tour.waypoints_m],
        "end_m": list(tour.end_m),
        "loiter_radius_m": tour.loiter_radius_m,
        "altitude_m": tour.altitude_m,
        "clockwise": tour.clockwise,
        "acceptance_radius_m": tour.acceptance_radius_m,
    }


def _describe(
    items: tuple[MissionItemInt, ...], mission: MissionSpec, flavour: Flavour
) -> dict[str, object]:
    try:
        tour: dict[str, object] | None = _tour_dict(
            items_to_tour(items, origin=mission.origin, flavour=flavour)
        )
        problem = None
    except ValueError as exc:
        tour, problem = None, str(exc)
    return {"items": [wire_fields(it) for it in items], "tour": tour, "not_a_tour": problem}


def _report(
    action: str,
    url: str,
    items: tuple[MissionItemInt, ...],
    mission: MissionSpec,
    flavour: Flavour,
    as_json: bool,
) -> None:
    info = {
        "action": action,
        "connect": url,
        "autopilot": flavour.value,
        "count": len(items),
        **_describe(items, mission, flavour),
    }
    if as_json:
        print(json.dumps(info))
        return
    if action == "clear":
        # ArduPilot keeps its home at seq 0 after MISSION_CLEAR_ALL; that is not a tour.
        home = " (only its home position, seq 0)" if items else ""
        print(
            f"cleared the mission on {url}: the vehicle now holds {len(items)} "
            f"item{'s' if len(items) != 1 else ''}{home}"
        )
        return
    print(f"{action}: {len(items)} items on {url}")
    tour = info["tour"]
    if isinstance(tour, dict):
        for k, (x, y) in enumerate(tour["waypoints_m"], start=1):
            print(f"  loiter {k}: ({x:.2f}, {y:.2f}) m, radius {tour['loiter_radius_m']:g} m")
    elif items:
        print(f"  not a tour mission: {info['not_a_tour']}")


def tour_to_upload(mission: MissionSpec, from_run: Path | None) -> MissionTour:
    """The nominal tour, or the learned one of ``from_run`` (which must fly this mission)."""
    if from_run is None:
        return nominal_tour(mission)
    tour, _source = learned_tour(RunStore(from_run))
    if (tour.start_m, tour.end_m) != (mission.start_m, mission.end_m) or len(
        tour.waypoints_m
    ) != len(mission.nodes):
        raise ConfigError(
            f"{from_run}: --from: the run flies another mission than "
            f"{mission.name!r} (start, end or node count differ)"
        )
    return tour


def main(args: argparse.Namespace) -> int:
    """Connect, do the action, print what the vehicle holds; 0 on success."""
    if not 0.0 < args.timeout < float("inf"):
        raise ConfigError(f"--timeout: expected a positive time, got {args.timeout}")
    mission = load_mission(args.mission)
    if args.from_run is not None and args.action != "upload":
        raise ConfigError(f"--from: only with upload, not {args.action}")
    tour = tour_to_upload(mission, args.from_run) if args.action == "upload" else None
    key = read_signing_key(args.signing_key_file) if args.signing_key_file else None
    with MavLink(args.connect, signing_key=key, baud=check_baud(args.baud)) as link:
        client = VehicleClient(link)
        client.wait_vehicle(args.timeout)
        if args.action == "upload":
            assert tour is not None
            held = client.upload_mission(tour_to_items(tour))
        elif args.action == "download":
            held = client.download_mission()
        else:
            client.clear_mission()
            held = client.download_mission()
    _report(args.action, args.connect, held, mission, client.flavour, args.json)
    return 0
