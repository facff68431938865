"""Autopilot flavours: what differs between ArduPlane and PX4 at the MAVLink edge (pure).

Two things differ for a ferry tour (docs/OPERATIONS.md, "ArduPlane vs PX4"):

- **the mission layout**: ArduPilot keeps home at seq 0, so the tour is uploaded as home, a,
  loiters, c; PX4 stores the mission from seq 0 with no home item, so the same tour is a,
  loiters, c (every seq one lower);
- **the flight modes**: ArduPlane's ``custom_mode`` is a mode number (AUTO 10, LOITER 12) and
  DO_SET_MODE carries it in param2; PX4's ``custom_mode`` is ``main_mode << 16 | sub_mode << 24``
  (AUTO = main 4 with sub MISSION 4 or LOITER 3) and DO_SET_MODE carries param2 = main mode,
  param3 = sub mode.

The flavour is read from the vehicle's HEARTBEAT (``autopilot`` field): MAV_AUTOPILOT_PX4 (12)
is PX4, anything else is treated as ArduPilot (the project's SITL and ArduPlane send 3).
"""

from __future__ import annotations

from enum import StrEnum

__all__ = [
    "MAV_AUTOPILOT_ARDUPILOTMEGA",
    "MAV_AUTOPILOT_PX4",
    "PX4_MAIN_AUTO",
    "PX4_SUB_LOITER",
    "PX4_SUB_MISSION",
    "Flavour",
    "FlightMode",
    "custom_mode",
    "do_set_mode_params",
    "first_tour_seq",
    "flavour_of",
    "has_home_item",
    "px4_custom_mode",
]

MAV_AUTOPILOT_ARDUPILOTMEGA = 3
MAV_AUTOPILOT_PX4 = 12
MAV_MODE_FLAG_CUSTOM_MODE_ENABLED = 1
PX4_MAIN_AUTO = 4
"""PX4_CUSTOM_MAIN_MODE_AUTO (PX4-Autopilot src/modules/commander/px4_custom_mode.h)."""
PX4_SUB_LOITER = 3
"""PX4_CUSTOM_SUB_MODE_AUTO_LOITER."""
PX4_SUB_MISSION = 4
"""PX4_CUSTOM_SUB_MODE_AUTO_MISSION."""
_PLANE_MODES = {"auto": 10, "loiter": 12}
"""ArduPlane mode numbers (pymavlink ``mode_mapping_apm``)."""


class Flavour(StrEnum):
    """Which autopilot family the vehicle is."""

    ARDUPILOT = "ardupilot"
    PX4 = "px4"


class FlightMode(StrEnum):
    """The two modes a ferry tour needs: fly the mission, or circle where it is."""

    AUTO = "auto"
    """ArduPlane AUTO / PX4 AUTO.MISSION."""
    LOITER = "loiter"
    """ArduPlane LOITER / PX4 AUTO.LOITER."""


_PX4_SUB = {FlightMode.AUTO: PX4_SUB_MISSION, FlightMode.LOITER: PX4_SUB_LOITER}


def flavour_of(mav_autopilot: int) -> Flavour:
    """The flavour of a HEARTBEAT's ``autopilot`` field (12 = PX4, else ArduPilot)."""
    return Flavour.PX4 if mav_autopilot == MAV_AUTOPILOT_PX4 else Flavour.ARDUPILOT


def has_home_item(flavour: Flavour) -> bool:
    """True when the vehicle keeps home at mission seq 0 (ArduPilot)."""
    return flavour is Flavour.ARDUPILOT


def first_tour_seq(flavour: Flavour) -> int:
    """Seq of the tour start a in the vehicle's mission: 1 (after home) or 0 (PX4)."""
    return 1 if has_home_item(flavour) else 0


def px4_custom_mode(main_mode: int, sub_mode: int) -> int:
    """PX4's HEARTBEAT ``custom_mode``: ``main_mode << 16 | sub_mode << 24``."""
    if not (0 <= main_mode <= 255 and 0 <= sub_mode <= 255):
        raise ValueError(f"PX4 main/sub modes are bytes, got {main_mode}/{sub_mode}")
    return main_mode << 16 | sub_mode << 24


def custom_mode(flavour: Flavour, mode: FlightMode) -> int:
    """The HEARTBEAT ``custom_mode`` the vehicle shows in ``mode``.

    ArduPlane: AUTO 10, LOITER 12. PX4: AUTO.MISSION 0x04040000, AUTO.LOITER 0x03040000.
    """
    if flavour is Flavour.PX4:
        return px4_custom_mode(PX4_MAIN_AUTO, _PX4_SUB[mode])
    return _PLANE_MODES[mode.value]


def do_set_mode_params(flavour: Flavour, mode: FlightMode) -> tuple[float, float, float]:
    """MAV_CMD_DO_SET_MODE (176) param1..3 for ``mode``.

    param1 is the custom-mode flag (1) for both; ArduPlane: param2 = mode number, param3 = 0;
    PX4: param2 = main mode (AUTO 4), param3 = sub mode (MISSION 4, LOITER 3).
    """
    flag = float(MAV_MODE_FLAG_CUSTOM_MODE_ENABLED)
    if flavour is Flavour.PX4:
        return flag, float(PX4_MAIN_AUTO), float(_PX4_SUB[mode])
    return flag, float(_PLANE_MODES[mode.value]), 0.0
