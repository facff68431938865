"""The aircraft's track as the GCS received it: GLOBAL_POSITION_INT fixes out of traffic.tlog.

The layering rule keeps pymavlink inside ``ferry_gcs.mavlink``, whose records do not include
GLOBAL_POSITION_INT, so this module reads the tlog's byte layout itself (MAVLINK.md §5.1):
repeated ``[uint64 big-endian µs since 1970][one MAVLink packet]``, the low 2 bits of the
timestamp 0 for received packets. Only packets the link already accepted are in the tlog (it
logs after parsing), so no CRC check is repeated here. Message 33's payload is
``time_boot_ms u32, lat i32, lon i32, alt i32, relative_alt i32, vx vy vz i16, hdg u16``, with
MAVLink 2's trailing zero bytes trimmed (restored before unpacking).
"""

from __future__ import annotations

import struct
from collections.abc import Iterator
from pathlib import Path

from ferry_gcs.geo import HasOrigin, lat_lon_e7_to_enu

__all__ = ["Fix", "position_fixes", "track_between"]

GLOBAL_POSITION_INT = 33
_PAYLOAD = struct.Struct("<IiiiihhhH")
_V1, _V2 = 0xFE, 0xFD
_SIGNED = 0x01

Fix = tuple[float, float, float]
"""(unix time [s], east [m], north [m])."""


def _packets(raw: bytes) -> Iterator[tuple[int, int, int, int, bytes]]:
    """(usec, sysid, compid, msgid, payload) per tlog record; stops at a torn tail."""
    i = 0
    while i + 8 + 8 <= len(raw):
        (usec,) = struct.unpack_from(">Q", raw, i)
        magic, plen = raw[i + 8], raw[i + 9]
        if magic == _V2:
            incompat, sysid, compid = raw[i + 10], raw[i + 13], raw[i + 14]
            msgid = int.from_bytes(raw[i + 15:i + 18], "little")
            head, tail = 10, 2 + (13 if incompat & _SIGNED else 0)
        elif magic == _V1:
            sysid, compid, msgid = raw[i + 11], raw[i + 12], raw[i + 13]
            head, tail = 6, 2
        else:
            return
        start = i + 8 + head
        end = start + plen + tail
        if end > len(raw):
            return
        yield usec, sysid, compid, msgid, raw[start:start + plen]
        i = end


def position_fixes(tlog: Path, origin: HasOrigin, *, system: int = 1, component: int = 1
                   ) -> list[Fix]:
    """Every received GLOBAL_POSITION_INT of the autopilot, in the mission's ENU frame."""
    if not tlog.exists():
        return []
    fixes: list[Fix] = []
    for usec, sysid, compid, msgid, payload in _packets(tlog.read_bytes()):
        if msgid != GLOBAL_POSITION_INT or usec & 3 or (sysid, compid) != (system, component):
            continue
        fields = _PAYLOAD.unpack(payload.ljust(_PAYLOAD.size, b"\0")[:_PAYLOAD.size])
        x_m, y_m = lat_lon_e7_to_enu(origin, fields[1], fields[2])
        fixes.append((usec / 1e6, x_m, y_m))
    return fixes


def track_between(fixes: list[Fix], start_s: float, end_s: float) -> list[list[float]]:
    """The (east, north) [m] of the fixes received in [start_s, end_s] (unix time)."""
    return [[x, y] for t, x, y in fixes if start_s <= t <= end_s]
