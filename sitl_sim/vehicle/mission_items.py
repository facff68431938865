"""Stored mission items and the vehicle's check of each uploaded item (ArduPilot-like codes).

An item is kept exactly as MISSION_ITEM_INT carries it (lat/lon degE7, z metres). The check
answers with the MAV_MISSION_RESULT a real ArduPlane would give: UNSUPPORTED for a command this
SITL cannot fly, UNSUPPORTED_FRAME, INVALID_PARAMn for NaN or out-of-range values (docs/SITL.md,
"Mission protocol").
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

__all__ = [
    "CMD",
    "FLYABLE_COMMANDS",
    "MissionItem",
    "Result",
    "check_item",
    "item_from_legacy",
    "readback_frame",
    "stored_as_arduplane",
]


class Result:
    """MAV_MISSION_RESULT values (common.xml)."""

    ACCEPTED = 0
    ERROR = 1
    UNSUPPORTED_FRAME = 2
    UNSUPPORTED = 3
    NO_SPACE = 4
    INVALID = 5
    INVALID_PARAM1 = 6
    INVALID_PARAM2 = 7
    INVALID_PARAM3 = 8
    INVALID_PARAM4 = 9
    INVALID_PARAM5_X = 10
    INVALID_PARAM6_Y = 11
    INVALID_PARAM7 = 12
    INVALID_SEQUENCE = 13
    DENIED = 14
    OPERATION_CANCELLED = 15


class CMD:
    """MAV_CMD ids the autopilot flies."""

    NAV_WAYPOINT = 16
    NAV_LOITER_UNLIM = 17
    NAV_LOITER_TURNS = 18
    NAV_LOITER_TIME = 19
    NAV_RETURN_TO_LAUNCH = 20
    NAV_TAKEOFF = 22
    DO_CHANGE_SPEED = 178


FLYABLE_COMMANDS = frozenset(vars(CMD)[k] for k in vars(CMD) if not k.startswith("_"))
_NAV_WITH_POSITION = frozenset(
    {
        CMD.NAV_WAYPOINT,
        CMD.NAV_LOITER_UNLIM,
        CMD.NAV_LOITER_TURNS,
        CMD.NAV_LOITER_TIME,
        CMD.NAV_TAKEOFF,
    }
)
_GLOBAL_INT_FRAMES = frozenset({0, 3, 5, 6})
"""GLOBAL (0) and GLOBAL_RELATIVE_ALT (3) as ArduPilot tolerates them, GLOBAL_INT (5),
GLOBAL_RELATIVE_ALT_INT (6). Terrain frames need terrain data we do not simulate."""
_MISSION_FRAME = 2
_MAX_ALT_M = 100_000.0
_MAX_LOITER_TURNS = 255.0


@dataclass(frozen=True, slots=True, kw_only=True)
class MissionItem:
    """One MISSION_ITEM_INT as stored (seq is its index in the mission)."""

    seq: int
    frame: int = 6
    command: int = CMD.NAV_WAYPOINT
    current: int = 0
    autocontinue: int = 1
    param1: float = 0.0
    param2: float = 0.0
    param3: float = 0.0
    param4: float = 0.0
    x: int = 0
    """Latitude [degE7]."""
    y: int = 0
    """Longitude [degE7]."""
    z: float = 0.0
    """Altitude [m] (relative to home in frame 6)."""

    @classmethod
    def from_msg(cls, msg: object) -> MissionItem:
        """Copy the fields of a MISSION_ITEM_INT message (or any object with those attributes)."""
        names = (
            "seq",
            "frame",
            "command",
            "current",
            "autocontinue",
            "param1",
            "param2",
            "param3",
            "param4",
            "x",
            "y",
            "z",
        )
        return cls(**{n: getattr(msg, n) for n in names})

    def fields(self, target: tuple[int, int]) -> dict[str, object]:
        """Keyword arguments of ``mission_item_int_send`` addressed to ``target``."""
        return {
            "target_system": target[0],
            "target_component": target[1],
            "seq": self.seq,
            "frame": self.frame,
            "command": self.command,
            "current": self.current,
            "autocontinue": self.autocontinue,
            "param1": self.param1,
            "param2": self.param2,
            "param3": self.param3,
            "param4": self.param4,
            "x": self.x,
            "y": self.y,
            "z": self.z,
            "mission_type": 0,
        }

    def legacy_fields(self, target: tuple[int, int]) -> dict[str, object]:
        """Keyword arguments of the deprecated ``mission_item_send`` (lat/lon in degrees)."""
        out = self.fields(target)
        out["x"], out["y"] = self.x * 1e-7, self.y * 1e-7
        return out


_LOITERS = frozenset({CMD.NAV_LOITER_UNLIM, CMD.NAV_LOITER_TURNS, CMD.NAV_LOITER_TIME})
_NON_INT_FRAME = {5: 0, 6: 3, 11: 10}
"""GLOBAL_INT -> GLOBAL, GLOBAL_RELATIVE_ALT_INT -> GLOBAL_RELATIVE_ALT, TERRAIN_ALT likewise."""


def stored_as_arduplane(item: MissionItem) -> MissionItem:
    """``item`` as ArduPlane's AP_Mission keeps it: a loiter radius (param3) in whole metres
    with its sign (the direction), NAV_WAYPOINT acceptance/pass radii (param2/3) in a byte."""
    if item.command in _LOITERS and math.isfinite(item.param3):
        return replace(
            item,
            param3=math.copysign(math.trunc(abs(item.param3)), item.param3) if item.param3 else 0.0,
        )
    if item.command == CMD.NAV_WAYPOINT:

        def byte(v: float) -> float:
            return float(min(max(math.trunc(v), 0), 255)) if math.isfinite(v) else v

        return replace(item, param2=byte(item.param2), param3=byte(item.param3))
    return item


def readback_frame(frame: int) -> int:
    """The frame number ArduPlane 4.6 answers a MISSION_ITEM_INT download with (non-INT twin)."""
    return _NON_INT_FRAME.get(frame, frame)


def item_from_legacy(msg: object) -> MissionItem:
    """A deprecated MISSION_ITEM (float degrees) as a stored item; degE7 rounded to nearest."""
    return MissionItem.from_msg(_LegacyView(msg))


class _LegacyView:
    def __init__(self, msg: object) -> None:
        self._msg = msg

    def __getattr__(self, name: str) -> object:
        value = getattr(self._msg, name)
        if name in ("x", "y"):
            return _deg_to_e7(float(value))
        return value


def _deg_to_e7(deg: float) -> int:
    # NaN/inf would crash int(); map them to an out-of-range value so check_item refuses them.
    if not math.isfinite(deg):
        return 2**31 - 1
    return int(round(deg * 1e7))


def check_item(item: MissionItem) -> int:
    """The MAV_MISSION_RESULT for one uploaded item (seq 0 = home is never refused)."""
    if item.seq == 0:
        return Result.ACCEPTED
    if item.command not in FLYABLE_COMMANDS:
        return Result.UNSUPPORTED
    if item.command in _NAV_WITH_POSITION:
        return _check_position(item)
    if item.frame not in _GLOBAL_INT_FRAMES | {_MISSION_FRAME}:
        return Result.UNSUPPORTED_FRAME
    if item.command == CMD.DO_CHANGE_SPEED:
        return _check_speed(item)
    return Result.ACCEPTED


def _check_position(item: MissionItem) -> int:
    if item.frame not in _GLOBAL_INT_FRAMES:
        return Result.UNSUPPORTED_FRAME
    if not -900_000_000 <= item.x <= 900_000_000:
        return Result.INVALID_PARAM5_X
    if not -1_800_000_000 <= item.y <= 1_800_000_000:
        return Result.INVALID_PARAM6_Y
    if not (math.isfinite(item.z) and abs(item.z) <= _MAX_ALT_M):
        return Result.INVALID_PARAM7
    radius_m = item.param3 if item.command != CMD.NAV_WAYPOINT else item.param2
    if not math.isfinite(radius_m):
        return Result.INVALID_PARAM3 if item.command != CMD.NAV_WAYPOINT else Result.INVALID_PARAM2
    if item.command == CMD.NAV_LOITER_TURNS and not 0.0 < item.param1 <= _MAX_LOITER_TURNS:
        return Result.INVALID_PARAM1
    if item.command == CMD.NAV_LOITER_TIME and not (
        math.isfinite(item.param1) and item.param1 >= 0.0
    ):
        return Result.INVALID_PARAM1
    return Result.ACCEPTED


def _check_speed(item: MissionItem) -> int:
    # param2 = speed [m/s]; -1 (and 0 in ArduPilot) mean "no change".
    speed_mps = item.param2
    if not math.isfinite(speed_mps) or (speed_mps < 0.0 and speed_mps != -1.0):
        return Result.INVALID_PARAM2
    return Result.ACCEPTED
