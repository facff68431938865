"""A tour <-> its MISSION_ITEM_INT records (pure; the wire contract's tour mission).

Layout (``Flavour.ARDUPILOT``, the canonical one the trial log stores): seq 0 home (ArduPilot
overwrites it with the vehicle's home, so it is written as the origin and ignored on decode);
seq 1 NAV_WAYPOINT at the tour start a; one NAV_LOITER_UNLIM per node at its waypoint, in tour
order, param3 = radius [m], + clockwise / - counter-clockwise; last NAV_WAYPOINT at the tour
end c. The two NAV_WAYPOINTs carry the mission's acceptance radius in param2 (ArduPlane's
per-item override of WP_RADIUS, whose 50 m default would end a leg 50 m early; 0 = the
autopilot's default). ``Flavour.PX4`` has no home item: a, loiters, c from seq 0
(``vehicle_items``). Frame MAV_FRAME_GLOBAL_RELATIVE_ALT_INT (6), x/y degE7 from the origin
through local ENU (``ferry_gcs.geo``), z = flight altitude above home [m].
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace

from ferry_gcs.geo import HasOrigin, enu_to_lat_lon_e7, lat_lon_e7_to_enu
from ferry_gcs.mavlink.flavour import Flavour, first_tour_seq
from ferry_gcs.mavlink.messages import MissionItemInt

__all__ = [
    "MAV_CMD_NAV_LOITER_UNLIM",
    "MAV_CMD_NAV_TAKEOFF",
    "MAV_CMD_NAV_WAYPOINT",
    "MAV_FRAME_GLOBAL",
    "MAV_FRAME_GLOBAL_INT",
    "MAV_FRAME_GLOBAL_RELATIVE_ALT",
    "MAV_FRAME_GLOBAL_RELATIVE_ALT_INT",
    "MissionTour",
    "items_to_tour",
    "mismatches",
    "same_frame",
    "stored_param",
    "tour_to_items",
    "vehicle_items",
]

MAV_CMD_NAV_WAYPOINT = 16
MAV_CMD_NAV_LOITER_UNLIM = 17
MAV_CMD_NAV_TAKEOFF = 22
MAV_FRAME_GLOBAL = 0
MAV_FRAME_GLOBAL_RELATIVE_ALT = 3
MAV_FRAME_GLOBAL_INT = 5
MAV_FRAME_GLOBAL_RELATIVE_ALT_INT = 6
MAV_FRAME_GLOBAL_TERRAIN_ALT = 10
MAV_FRAME_GLOBAL_TERRAIN_ALT_INT = 11
_RELATIVE_FRAMES = (MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, MAV_FRAME_GLOBAL_RELATIVE_ALT)
_NON_INT_FRAME = {
    MAV_FRAME_GLOBAL_INT: MAV_FRAME_GLOBAL,
    MAV_FRAME_GLOBAL_RELATIVE_ALT_INT: MAV_FRAME_GLOBAL_RELATIVE_ALT,
    MAV_FRAME_GLOBAL_TERRAIN_ALT_INT: MAV_FRAME_GLOBAL_TERRAIN_ALT,
}
"""An _INT frame -> its non-INT twin: the same frame, lat/lon as degE7 integers or as degrees.
ArduPlane 4.6 answers a MISSION_ITEM_INT download with the non-INT number
(measured, docs/PROTOCOL.md §3)."""
_BYTE_PARAMS = {MAV_CMD_NAV_WAYPOINT: ("param2", "param3")}
"""ArduPlane stores NAV_WAYPOINT's acceptance and pass radii as whole metres in a byte."""
_WHOLE_METRE_PARAMS = {MAV_CMD_NAV_LOITER_UNLIM: ("param3",)}
"""ArduPlane stores a NAV_LOITER_UNLIM radius as whole metres (51.566 reads back as 51)."""
_ALT_STORAGE_M = 0.01
"""ArduPilot stores altitude in cm: downloads differ from uploads by up to this [m]."""

XY = tuple[float, float]


@dataclass(frozen=True, slots=True, kw_only=True)
class MissionTour:
    """What a tour mission says, in the mission's local ENU frame."""

    origin: HasOrigin
    """ENU origin; also written as home (seq 0)."""
    start_m: XY
    """Tour start a (x east, y north) [m]."""
    waypoints_m: tuple[XY, ...]
    """Loiter centre per node, in tour order [m]."""
    end_m: XY
    """Tour end c [m]."""
    loiter_radius_m: float
    """Radius of every loiter circle [m], > 0."""
    altitude_m: float
    """Flight altitude above home [m]."""
    clockwise: bool = True
    """Loiter direction (ArduPlane's default: clockwise)."""
    acceptance_radius_m: float = 0.0
    """NAV_WAYPOINT param2 of a and c [m] (0 = the autopilot's WP_RADIUS)."""

    def __post_init__(self) -> None:
        if not self.loiter_radius_m > 0 or not math.isfinite(self.loiter_radius_m):
            raise ValueError(f"loiter_radius_m must be finite and > 0, got {self.loiter_radius_m}")
        if not math.isfinite(self.altitude_m):
            raise ValueError(f"altitude_m must be finite, got {self.altitude_m}")


def _item(
    seq: int,
    command: int,
    origin: HasOrigin,
    xy_m: XY,
    z_m: float,
    param2: float = 0.0,
    param3: float = 0.0,
) -> MissionItemInt:
    lat_e7, lon_e7 = enu_to_lat_lon_e7(origin, xy_m[0], xy_m[1])
    return MissionItemInt(
        seq=seq,
        frame=MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
        command=command,
        x=lat_e7,
        y=lon_e7,
        z=z_m,
        param2=param2,
        param3=param3,
        autocontinue=1,
    )


def tour_to_items(
    tour: MissionTour, *, flavour: Flavour = Flavour.ARDUPILOT
) -> tuple[MissionItemInt, ...]:
    """The tour's mission: home, a, one NAV_LOITER_UNLIM per waypoint, c (seq 0..n+2).

    ``Flavour.PX4``: the same without home, a at seq 0 (seq 0..n+1).
    """
    signed_r_m = tour.loiter_radius_m if tour.clockwise else -tour.loiter_radius_m
    accept_m = tour.acceptance_radius_m
    items = [
        _item(0, MAV_CMD_NAV_WAYPOINT, tour.origin, (0.0, 0.0), 0.0),
        _item(1, MAV_CMD_NAV_WAYPOINT, tour.origin, tour.start_m, tour.altitude_m, param2=accept_m),
    ]
    for k, xy_m in enumerate(tour.waypoints_m):
        items.append(
            _item(
                2 + k,
                MAV_CMD_NAV_LOITER_UNLIM,
                tour.origin,
                xy_m,
                tour.altitude_m,
                param3=signed_r_m,
            )
        )
    items.append(
        _item(
            len(items),
            MAV_CMD_NAV_WAYPOINT,
            tour.origin,
            tour.end_m,
            tour.altitude_m,
            param2=accept_m,
        )
    )
    return vehicle_items(items, flavour)


def vehicle_items(items: Sequence[MissionItemInt], flavour: Flavour) -> tuple[MissionItemInt, ...]:
    """The canonical (home at seq 0) mission as ``flavour`` stores it.

    ArduPilot: unchanged. PX4: seq 0 (home) dropped and the rest renumbered from 0.
    """
    skip = 1 - first_tour_seq(flavour)
    return tuple(replace(it, seq=k) for k, it in enumerate(items[skip:]))


def _check_shape(items: Sequence[MissionItemInt], first: int) -> None:
    if len(items) - first < 3:
        raise ValueError(
            f"a tour mission has {'home, ' if first else ''}a, >= 1 loiter and c; "
            f"got {len(items)} items"
        )
    for k, it in enumerate(items):
        if it.seq != k:
            raise ValueError(f"item {k} has seq {it.seq}")
    for it in items[first:]:
        if it.frame not in _RELATIVE_FRAMES:
            raise ValueError(
                f"item {it.seq}: frame {it.frame}, expected "
                f"{MAV_FRAME_GLOBAL_RELATIVE_ALT_INT} (GLOBAL_RELATIVE_ALT_INT)"
            )
    ends = (items[first], items[-1])
    if any(it.command != MAV_CMD_NAV_WAYPOINT for it in ends):
        raise ValueError("the tour's first and last items must be NAV_WAYPOINT (16)")
    odd = [it.seq for it in items[first + 1 : -1] if it.command != MAV_CMD_NAV_LOITER_UNLIM]
    if odd:
        raise ValueError(f"item {odd[0]}: expected NAV_LOITER_UNLIM (17)")


def items_to_tour(
    items: Sequence[MissionItemInt], *, origin: HasOrigin, flavour: Flavour = Flavour.ARDUPILOT
) -> MissionTour:
    """Decode a (possibly downloaded) tour mission in ``flavour``'s layout.

    ArduPilot: seq 0 (home) is ignored, a is seq 1. PX4: a is seq 0. Raises ``ValueError``
    when the items are not a tour mission: wrong layout, frame or commands, or loiters that
    disagree on radius/direction or items on altitude.
    """
    first = first_tour_seq(flavour)
    _check_shape(items, first)
    loiters = items[first + 1 : -1]
    radii_m = {abs(it.param3) for it in loiters}
    signs = {it.param3 > 0 for it in loiters}
    if len(radii_m) != 1 or len(signs) != 1 or 0.0 in radii_m:
        raise ValueError(
            f"loiters disagree on radius/direction: param3 = {[it.param3 for it in loiters]}"
        )
    alts_m = [it.z for it in items[first:]]
    if max(alts_m) - min(alts_m) > _ALT_STORAGE_M:
        raise ValueError(f"tour items disagree on altitude: {alts_m}")

    def xy(it: MissionItemInt) -> XY:
        return lat_lon_e7_to_enu(origin, it.x, it.y)

    return MissionTour(
        origin=origin,
        start_m=xy(items[first]),
        waypoints_m=tuple(xy(it) for it in loiters),
        end_m=xy(items[-1]),
        loiter_radius_m=radii_m.pop(),
        altitude_m=items[first].z,
        clockwise=signs.pop(),
        acceptance_radius_m=max(items[first].param2, 0.0),
    )


def _close(a: float, b: float, tol: float) -> bool:
    if math.isnan(a) or math.isnan(b):
        return math.isnan(a) and math.isnan(b)
    return abs(a - b) <= tol


def same_frame(sent: int, got: int) -> bool:
    """True when ``got`` is the frame ``sent`` or its non-INT twin (ArduPlane's read-back)."""
    return got == sent or got == _NON_INT_FRAME.get(sent)


def stored_param(command: int, name: str, value: float) -> float:
    """``value`` as ArduPlane stores param ``name`` of ``command`` (whole metres; bytes clip).

    The sign of a loiter radius (the direction) is kept; NaN and other params pass unchanged.
    """
    if math.isnan(value):
        return value
    if name in _BYTE_PARAMS.get(command, ()):
        return float(min(max(math.trunc(value), 0), 255))
    if name in _WHOLE_METRE_PARAMS.get(command, ()):
        return math.copysign(math.trunc(abs(value)), value) if value else 0.0
    return value


def mismatches(
    sent: Sequence[MissionItemInt],
    got: Sequence[MissionItemInt],
    *,
    e7_tol: int = 1,
    param_tol: float = 1e-4,
    z_tol_m: float = _ALT_STORAGE_M,
    flavour: Flavour = Flavour.ARDUPILOT,
) -> list[str]:
    """Differences between an uploaded and a downloaded mission, one line each (empty = same).

    Both are in ``flavour``'s layout; for ArduPilot seq 0 is skipped (it stores home there).
    What the autopilot's storage does to an item is not a difference: a frame may come back as
    its non-INT twin (3 for 6, 0 for 5), a param may come back at ArduPlane's storage precision
    (``stored_param``: loiter radius, NAV_WAYPOINT radii in whole metres), and ``e7_tol``
    allows for GCSs and autopilots that truncate degE7 instead of rounding.
    """
    if len(sent) != len(got):
        return [f"item count: sent {len(sent)}, vehicle holds {len(got)}"]
    out = []
    first = first_tour_seq(flavour)
    for a, b in zip(sent[first:], got[first:], strict=True):
        if not same_frame(a.frame, b.frame):
            out.append(f"item {a.seq} frame: sent {a.frame}, got {b.frame}")
        for name in ("command", "autocontinue"):
            if getattr(a, name) != getattr(b, name):
                out.append(f"item {a.seq} {name}: sent {getattr(a, name)}, got {getattr(b, name)}")
        for name in ("x", "y"):
            if abs(getattr(a, name) - getattr(b, name)) > e7_tol:
                out.append(f"item {a.seq} {name}: sent {getattr(a, name)}, got {getattr(b, name)}")
        if not _close(a.z, b.z, z_tol_m):
            out.append(f"item {a.seq} z: sent {a.z}, got {b.z}")
        for name in ("param1", "param2", "param3", "param4"):
            value, held = getattr(a, name), getattr(b, name)
            if not (
                _close(value, held, param_tol)
                or _close(stored_param(a.command, name, value), held, param_tol)
            ):
                out.append(f"item {a.seq} {name}: sent {value}, got {held}")
    return out
