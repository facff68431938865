"""The aircraft's track as the GCS received it: GLOBAL_POSITION_INT fixes out of traffic.tlog.

The tlog is read through ``ferry_gcs.mavlink.read_tlog`` (pymavlink, like a live link), so a
torn tail or a foreign packet is skipped the same way the link skips it.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ferry_gcs.geo import HasOrigin, lat_lon_e7_to_enu_many
from ferry_gcs.mavlink.messages import GlobalPositionInt
from ferry_gcs.mavlink.tlog import read_tlog

__all__ = ["GLOBAL_POSITION_INT", "Fix", "position_fixes", "track_between"]

GLOBAL_POSITION_INT = 33
"""Its message id, for the stream-rate request (SET_MESSAGE_INTERVAL)."""

Fix = tuple[float, float, float]
"""(unix time [s], east [m], north [m])."""


def position_fixes(
    tlog: Path, origin: HasOrigin, *, system: int = 1, component: int = 1
) -> list[Fix]:
    """Every received GLOBAL_POSITION_INT of the autopilot, in the mission's ENU frame."""
    if not tlog.exists():
        return []
    times_s: list[float] = []
    lat_lon_e7: list[tuple[int, int]] = []
    for rec in read_tlog(tlog, types=(GlobalPositionInt,)):
        msg = rec.msg
        if rec.sent or (msg.src_system, msg.src_component) != (system, component):
            continue
        times_s.append(rec.time_s)
        lat_lon_e7.append((msg.lat, msg.lon))  # type: ignore[attr-defined]
    if not times_s:
        return []
    lat_lon = np.array(lat_lon_e7, dtype=np.int64)
    east_m, north_m = lat_lon_e7_to_enu_many(origin, lat_lon[:, 0], lat_lon[:, 1])
    return list(zip(times_s, east_m.tolist(), north_m.tolist(), strict=True))


def track_between(fixes: list[Fix], start_s: float, end_s: float) -> list[list[float]]:
    """The (east, north) [m] of the fixes received in [start_s, end_s] (unix time)."""
    return [[x, y] for t, x, y in fixes if start_s <= t <= end_s]
