"""Which autopilot the SITL pretends to be on the wire: ArduPlane (default) or PX4.

Inside, the autopilot is one and the same (ArduPlane mode numbers, the mission stored with home
at index 0): a personality only translates at the wire.

- **ArduPlane**: HEARTBEAT autopilot ARDUPILOTMEGA (3); custom_mode = the ArduPlane mode number;
  mission seq 0 is home. As ArduPlane 4.6.2 on the wire (measured, docs/SITL.md): an upload asks
  with the legacy MISSION_REQUEST (40); a download answers MISSION_ITEM_INT with the non-INT frame
  numbers (3 for 6, 0 for 5); loiter radii are stored as whole metres and NAV_WAYPOINT radii as
  bytes; at the mission's end it switches to RTL; SET_MESSAGE_INTERVAL faster than 1.25 main-loop
  periods (25 ms at 50 Hz) is DENIED; an upload re-requests an item after 1 s of silence and is
  cancelled 8 s after its last item, DENYing every download and another peer's upload meanwhile;
  a stray item is NACKed INVALID_SEQUENCE and the mission is edited in place, item by item
  (``mission_server.py``); a mission uploaded after the last one was completed keeps
  MISSION_CURRENT.seq where it was; outside AUTO MISSION_CURRENT.mission_mode is 0.
- **PX4**: HEARTBEAT autopilot PX4 (12); custom_mode = ``main_mode << 16 | sub_mode << 24``
  (AUTO.MISSION, AUTO.LOITER, AUTO.RTL, MANUAL); DO_SET_MODE param2 = main mode, param3 = sub
  mode; the mission is stored from seq 0 with no home item, so every wire seq (uploads,
  downloads, MISSION_CURRENT, MISSION_ITEM_REACHED, set-current, MISSION_START's first item) is
  the internal index − 1.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["ARDUPLANE", "PERSONALITIES", "PX4", "Personality"]

_PLANE_MANUAL, _PLANE_AUTO, _PLANE_RTL, _PLANE_LOITER = 0, 10, 11, 12
_PX4_MAIN_MANUAL, _PX4_MAIN_AUTO = 1, 4
_PX4_SUB_LOITER, _PX4_SUB_MISSION, _PX4_SUB_RTL = 3, 4, 5
_PX4_MODES = {
    _PLANE_MANUAL: (_PX4_MAIN_MANUAL, 0),
    _PLANE_AUTO: (_PX4_MAIN_AUTO, _PX4_SUB_MISSION),
    _PLANE_RTL: (_PX4_MAIN_AUTO, _PX4_SUB_RTL),
    _PLANE_LOITER: (_PX4_MAIN_AUTO, _PX4_SUB_LOITER),
}
"""Internal (ArduPlane) mode -> PX4 (main mode, sub mode) (PX4 px4_custom_mode.h)."""
_FROM_PX4 = {main_sub: plane for plane, main_sub in _PX4_MODES.items()}
_NO_MODE = -1
"""A mode the personality does not know: the autopilot refuses it (DENIED)."""


def _px4_word(main_mode: int, sub_mode: int) -> int:
    return main_mode << 16 | sub_mode << 24


@dataclass(frozen=True, slots=True, kw_only=True)
class Personality:
    """The wire face of the autopilot."""

    name: str
    mav_autopilot: int
    """HEARTBEAT.autopilot: 3 ARDUPILOTMEGA, 12 PX4."""
    home_item: bool
    """Mission seq 0 is home (ArduPilot) or the first mission item (PX4)."""
    legacy_upload_request: bool = False
    """Uploads ask with MISSION_REQUEST (40), as ArduPilot, instead of MISSION_REQUEST_INT."""
    non_int_readback: bool = False
    """Downloads answer MISSION_ITEM_INT with the non-INT frame numbers (ArduPilot)."""
    whole_metre_radii: bool = False
    """Loiter radii stored as whole metres, NAV_WAYPOINT radii as bytes (ArduPilot)."""
    rtl_at_mission_end: bool = False
    """After the mission's last item the mode becomes RTL (ArduPlane)."""
    loop_rate_hz: float = 0.0
    """Main loop rate [Hz]: shorter message intervals than 1.25 periods are DENIED (0: none)."""
    idle_mission_mode: int = 2
    """MISSION_CURRENT.mission_mode outside AUTO: 2 "suspended" (spec), 0 for ArduPlane 4.6.2
    (its mode does not require a mission: measured 0 in MANUAL, LOITER and RTL)."""
    upload_retry_s: float = 0.25
    """During an upload, re-send the pending item request after this much silence [s] (PX4
    ``MAVLINK_MISSION_RETRY_TIMEOUT_DEFAULT``; ArduPlane 1 s, MissionItemProtocol ``update()``)."""
    upload_timeout_s: float = 5.0
    """Cancel an upload this long after its last received item [s]; until then downloads and
    other peers' uploads are DENIED (PX4 ``MAVLINK_MISSION_PROTOCOL_TIMEOUT_DEFAULT``; ArduPlane
    8 s, ``upload_timeout_ms``)."""
    reacks_last_item: bool = True
    """A repeat of an accepted upload's last item (the GCS missed the ACK) is ACKed again (the
    protocol's recommendation, PX4); ArduPlane 4.6.2, no longer receiving, answers any item
    MISSION_ERROR (GCS_Common.cpp ``handle_mission_item``), so the GCS must read back."""
    arduplane_mission_protocol: bool = False
    """The rest of ArduPlane 4.6.2's MissionItemProtocol (``mission_server.py``): a stray item
    NACKed INVALID_SEQUENCE, the mission edited in place (an unfinished upload leaves a mix),
    a legacy MISSION_REQUEST answered during an upload, COUNT + ERROR past the mission's end,
    mission types other than 0–2 (255 too) UNSUPPORTED."""
    keeps_current_index: bool = False
    """A mission uploaded after the last one was completed leaves MISSION_CURRENT.seq where it
    was (ArduPlane: item 1 of a finished takeoff mission stays current for the new tour)."""

    @property
    def seq_offset(self) -> int:
        """Internal mission index − wire seq (1 for PX4: no home item on the wire)."""
        return 0 if self.home_item else 1

    def custom_mode(self, plane_mode: int) -> int:
        """HEARTBEAT.custom_mode of the internal mode."""
        if self.home_item:
            return plane_mode
        main, sub = _PX4_MODES.get(plane_mode, (0, 0))
        return _px4_word(main, sub)

    def mode_of_custom(self, custom_mode: int) -> int:
        """Internal mode of a SET_MODE ``custom_mode`` (−1 = unknown)."""
        if self.home_item:
            return custom_mode
        main, sub = (custom_mode >> 16) & 0xFF, (custom_mode >> 24) & 0xFF
        return _FROM_PX4.get((main, sub), _NO_MODE)

    def mode_of_command(self, param2: float, param3: float) -> int:
        """Internal mode of MAV_CMD_DO_SET_MODE's param2 (and, for PX4, param3) (−1 = unknown)."""
        if self.home_item:
            return int(param2)
        return _FROM_PX4.get((int(param2), int(param3)), _NO_MODE)


ARDUPLANE = Personality(
    name="ardupilot",
    mav_autopilot=3,
    home_item=True,
    legacy_upload_request=True,
    non_int_readback=True,
    whole_metre_radii=True,
    rtl_at_mission_end=True,
    loop_rate_hz=50.0,
    upload_retry_s=1.0,
    upload_timeout_s=8.0,
    reacks_last_item=False,
    arduplane_mission_protocol=True,
    keeps_current_index=True,
    idle_mission_mode=0,
)
PX4 = Personality(name="px4", mav_autopilot=12, home_item=False)
PERSONALITIES = {p.name: p for p in (ARDUPLANE, PX4)}
"""``ferry-sitl serve --autopilot NAME``."""
