"""Is the mission's origin where the vehicle is? One rule for the live check and ``validate``.

A mission's points are metres east/north of its ``origin``; the aircraft flies them wherever
its home is. An origin far from the vehicle's home (a mission file for another field, a
lat/lon typo) would send it on a tour it cannot reach: the first tour then fails, after
minutes, with "item 3 not reached". So a session compares the vehicle's home (HOME_POSITION)
with the origin before anything flies, and ``ferry-gcs validate MISSION --world WORLD``
compares the world's origin offline. Far = more than ``HOME_FAR_M`` or twice the mission's
own extent (the farthest of a, c and the nodes from the origin), whichever is larger.
"""

from __future__ import annotations

import math

from ferry_gcs.config.schema import MissionSpec
from ferry_gcs.geo import lat_lon_e7_to_enu

__all__ = ["HOME_FAR_M", "home_problem"]

HOME_FAR_M = 2000.0
"""The least distance [m] between the vehicle's home and the mission's origin that is refused."""


def _extent_m(mission: MissionSpec) -> float:
    points = [mission.start_m, mission.end_m, *(n.assumed_position_m for n in mission.nodes)]
    return max(math.hypot(x, y) for x, y in points)


def home_problem(
    mission: MissionSpec,
    lat_deg: float,
    lon_deg: float,
    *,
    where: str,
    whose: str = "the vehicle's home",
) -> str | None:
    """One line when ``whose`` position is too far from the mission's origin; None if near."""
    x_m, y_m = lat_lon_e7_to_enu(mission.origin, round(lat_deg * 1e7), round(lon_deg * 1e7))
    dist_m = math.hypot(x_m, y_m)
    limit_m = max(HOME_FAR_M, 2.0 * _extent_m(mission))
    if dist_m <= limit_m:
        return None
    o = mission.origin
    return (
        f"{where}: origin: {whose} ({lat_deg:.6f}, {lon_deg:.6f}) is {dist_m / 1000:.1f} km "
        f"from the mission's origin ({o.lat_deg:.6f}, {o.lon_deg:.6f}); at most "
        f"{limit_m / 1000:.1f} km is flown (a mission for another field, or a typo?)"
    )
