"""Mission files for other ground stations: QGC WPL 110 and QGroundControl ``.plan``.

Input is the codec's MISSION_ITEM_INT records as dicts (seq 0 = home, lat/lon degE7, frame 6 =
GLOBAL_RELATIVE_ALT_INT). WPL line 0 is home (CURRENT=1, frame 0 absolute), the mission follows
in frame 3 (GLOBAL_RELATIVE_ALT) with lat/lon in plain degrees. A ``.plan`` carries home as
``plannedHomePosition``, lists the items without it, names the firmware and vehicle type of the
autopilot that flew the run (its HEARTBEAT in traffic.tlog) and carries the mission's geofence
in QGroundControl's ``geoFence`` section (inclusion polygon and circle).

Flown without ferry, the NAV_LOITER_UNLIM items circle until something releases them (in a ferry
tour the field releases each one when the node's data is in): ``LOITER_WARNING``.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from ferry_gcs.config import MissionSpec, load_mission
from ferry_gcs.daemon.records import ReferenceTour
from ferry_gcs.daemon.store import MISSION, TLOG, RunStore
from ferry_gcs.daemon.tour_setup import items_to_dicts, mission_tour
from ferry_gcs.errors import ConfigError
from ferry_gcs.geo import enu_to_lat_lon_deg
from ferry_gcs.mavlink.codec import MissionTour, tour_to_items
from ferry_gcs.mavlink.messages import Heartbeat
from ferry_gcs.mavlink.tlog import read_tlog

__all__ = [
    "LOITER_WARNING",
    "LearnedMission",
    "PlanFence",
    "VehicleIdentity",
    "learned_mission_items",
    "learned_tour",
    "plan_fence",
    "plan_json",
    "vehicle_identity",
    "wpl_text",
]

LOITER_WARNING = (
    "the tour's NAV_LOITER_UNLIM items circle until released: flown without ferry "
    "(no field to release them) the aircraft stays in the first loiter until you "
    "advance the mission (e.g. MAV_CMD_DO_SET_MISSION_CURRENT, or 'next waypoint')"
)


@dataclass(frozen=True, slots=True, kw_only=True)
class LearnedMission:
    """The tour mission at the learned waypoints θ_w (no exploration draw)."""

    items: list[dict[str, Any]]
    home_alt_amsl_m: float
    cruise_speed_mps: float
    """The Reference tour's length / duration (the mission file does not hold the speed)."""
    source: str


def learned_tour(store: RunStore) -> tuple[MissionTour, str]:
    """The tour at θ_w after the last trial (Reference before any), and what it is."""
    mission = load_mission(store.file(MISSION))
    reference = _reference(store)
    trials = store.trials()
    if trials:
        waypoints = [list(w) for w in trials[-1].theta_waypoints_after_m]
        source = f"theta_w after trial {trials[-1].trial + 1}"
    else:
        waypoints = reference.waypoints_m
        source = "Reference waypoints (no trial yet)"
    pts = [(float(x), float(y)) for x, y in waypoints]
    if mission.geofence is not None:
        pts = [(float(x), float(y)) for x, y in mission.geofence.clamp(pts)]
    return mission_tour(mission, tuple(pts)), source


def learned_mission_items(store: RunStore) -> LearnedMission:
    """Items of the latest learned mission: θ_w after the last trial (Reference before any)."""
    tour, source = learned_tour(store)
    reference = _reference(store)
    speed = reference.length_m / reference.duration_s if reference.duration_s else 0.0
    return LearnedMission(
        items=items_to_dicts(tour_to_items(tour)),
        home_alt_amsl_m=tour.origin.alt_m,
        cruise_speed_mps=speed,
        source=source,
    )


def _reference(store: RunStore) -> ReferenceTour:
    reference = store.reference()
    if reference is None:
        raise ConfigError(f"{store.file('reference.json')}: missing: nothing flown yet")
    return reference


MAV_FRAME_GLOBAL = 0
MAV_FRAME_GLOBAL_RELATIVE_ALT = 3
MAV_AUTOPILOT_ARDUPILOTMEGA = 3
MAV_AUTOPILOT_PX4 = 12
MAV_TYPE_FIXED_WING = 1


@dataclass(frozen=True, slots=True, kw_only=True)
class VehicleIdentity:
    """The autopilot that flew the run, as its HEARTBEAT said."""

    firmware_type: int = MAV_AUTOPILOT_ARDUPILOTMEGA
    """MAV_AUTOPILOT (3 ArduPilot, 12 PX4): QGC's ``firmwareType``."""
    vehicle_type: int = MAV_TYPE_FIXED_WING
    """MAV_TYPE (1 fixed wing): QGC's ``vehicleType``."""
    known: bool = False
    """False: no HEARTBEAT in the run's tlog; the ArduPilot fixed-wing default."""


def vehicle_identity(store: RunStore, *, system: int = 1, component: int = 1) -> VehicleIdentity:
    """The first HEARTBEAT the GCS received from the autopilot in traffic.tlog."""
    if not store.file(TLOG).exists():
        return VehicleIdentity()
    for rec in read_tlog(store.file(TLOG), types=(Heartbeat,)):
        msg = rec.msg
        ours = (msg.src_system, msg.src_component) == (system, component)
        if isinstance(msg, Heartbeat) and not rec.sent and ours:
            return VehicleIdentity(
                firmware_type=int(msg.autopilot), vehicle_type=int(msg.type), known=True
            )
    return VehicleIdentity()


@dataclass(frozen=True, slots=True, kw_only=True)
class PlanFence:
    """A geofence in degrees: inclusion polygon [(lat, lon)] and circle about the origin."""

    polygon_deg: tuple[tuple[float, float], ...] = ()
    circle_center_deg: tuple[float, float] | None = None
    circle_radius_m: float | None = None


def plan_fence(mission: MissionSpec) -> PlanFence:
    """The mission's geofence (x, y about the origin) as QGC wants it, in degrees."""
    fence = mission.geofence
    if fence is None:
        return PlanFence()
    return PlanFence(
        polygon_deg=tuple(enu_to_lat_lon_deg(mission.origin, x, y) for x, y in fence.polygon_m),
        circle_center_deg=(mission.origin.lat_deg, mission.origin.lon_deg)
        if fence.max_radius_m is not None
        else None,
        circle_radius_m=fence.max_radius_m,
    )


def _deg(e7: int) -> float:
    return int(e7) / 1e7


def wpl_text(items: Sequence[dict[str, Any]], *, home_alt_amsl_m: float) -> str:
    """A QGC WPL 110 file of a tour mission (``items[0]`` is home)."""
    home, rest = items[0], items[1:]
    lines = ["QGC WPL 110", _wpl_line(0, 1, MAV_FRAME_GLOBAL, home, alt_m=home_alt_amsl_m)]
    lines += [
        _wpl_line(i, 0, MAV_FRAME_GLOBAL_RELATIVE_ALT, it, alt_m=float(it["z"]))
        for i, it in enumerate(rest, start=1)
    ]
    return "\n".join(lines) + "\n"


def _wpl_line(index: int, current: int, frame: int, it: dict[str, Any], *, alt_m: float) -> str:
    fields = [
        str(index),
        str(current),
        str(frame),
        str(int(it["command"])),
        *(f"{float(it[f'param{k}']):.8g}" for k in range(1, 5)),
        f"{_deg(it['x']):.7f}",
        f"{_deg(it['y']):.7f}",
        f"{alt_m:.6f}",
        str(int(it.get("autocontinue", 1))),
    ]
    return "\t".join(fields)


def plan_json(
    items: Sequence[dict[str, Any]],
    *,
    home_alt_amsl_m: float,
    cruise_speed_mps: float,
    fence: PlanFence | None = None,
    vehicle: VehicleIdentity | None = None,
) -> str:
    """A QGroundControl ``.plan`` (JSON) of a tour mission (``items[0]`` is home)."""
    vehicle = vehicle or VehicleIdentity()
    fence = fence or PlanFence()
    polygons = (
        [
            {
                "inclusion": True,
                "version": 1,
                "polygon": [[lat, lon] for lat, lon in fence.polygon_deg],
            }
        ]
        if fence.polygon_deg
        else []
    )
    circles = (
        [
            {
                "inclusion": True,
                "version": 1,
                "circle": {
                    "center": list(fence.circle_center_deg),
                    "radius": float(fence.circle_radius_m or 0.0),
                },
            }
        ]
        if fence.circle_center_deg is not None
        else []
    )
    home = items[0]
    simple = [
        {
            "type": "SimpleItem",
            "autoContinue": bool(int(it.get("autocontinue", 1))),
            "command": int(it["command"]),
            "frame": MAV_FRAME_GLOBAL_RELATIVE_ALT,
            "params": [float(it[f"param{k}"]) for k in range(1, 5)]
            + [_deg(it["x"]), _deg(it["y"]), float(it["z"])],
            "doJumpId": i,
            "Altitude": float(it["z"]),
            "AltitudeMode": 1,
            "AMSLAltAboveTerrain": None,
        }
        for i, it in enumerate(items[1:], start=1)
    ]
    plan = {
        "fileType": "Plan",
        "version": 1,
        "groundStation": "ferry-gcs",
        "mission": {
            "version": 2,
            "firmwareType": vehicle.firmware_type,
            "vehicleType": vehicle.vehicle_type,
            "cruiseSpeed": float(cruise_speed_mps),
            "hoverSpeed": 0.0,
            "plannedHomePosition": [_deg(home["x"]), _deg(home["y"]), float(home_alt_amsl_m)],
            "items": simple,
        },
        "geoFence": {"version": 2, "circles": circles, "polygons": polygons},
        "rallyPoints": {"version": 2, "points": []},
    }
    return json.dumps(plan, indent=2) + "\n"
