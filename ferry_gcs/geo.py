"""Local ENU metres <-> WGS84 latitude/longitude [degE7] about a mission origin (pymap3d).

Used only at the MAVLink edge: the learner works in the local frame, the wire in degE7 integers
(1e-7 deg is about 1.1 cm of latitude). Points are placed on the origin's tangent plane (u = 0),
which is what "local ENU at altitude z" means for the tours; the inverse puts the point back on
that plane, so the round trip is exact to the degE7 rounding at any mission scale.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np
import pymap3d

__all__ = [
    "GeoOrigin",
    "HasOrigin",
    "enu_to_lat_lon_deg",
    "enu_to_lat_lon_e7",
    "lat_lon_e7_to_enu",
    "lat_lon_e7_to_enu_many",
]

_E7 = 1e7
_PLANE_ITERATIONS = 8
_PLANE_TOL_M = 1e-6


class HasOrigin(Protocol):
    """Anything with an origin's geodetic position (a mission's ``origin`` section)."""

    @property
    def lat_deg(self) -> float: ...
    @property
    def lon_deg(self) -> float: ...
    @property
    def alt_m(self) -> float: ...


@dataclass(frozen=True, slots=True, kw_only=True)
class GeoOrigin:
    """The ENU frame's origin."""

    lat_deg: float
    """Geodetic latitude [deg], WGS84."""
    lon_deg: float
    """Longitude [deg], WGS84."""
    alt_m: float = 0.0
    """Height of the origin above the WGS84 ellipsoid [m] (home altitude)."""

    def __post_init__(self) -> None:
        if not -90.0 <= self.lat_deg <= 90.0 or not -180.0 <= self.lon_deg <= 180.0:
            raise ValueError(f"origin ({self.lat_deg}, {self.lon_deg}) deg is not on the globe")


def enu_to_lat_lon_deg(origin: HasOrigin, x_m: float, y_m: float) -> tuple[float, float]:
    """Latitude and longitude [deg] of the point ``x_m`` east, ``y_m`` north of ``origin``."""
    lat, lon, _h = pymap3d.enu2geodetic(x_m, y_m, 0.0, origin.lat_deg, origin.lon_deg, origin.alt_m)
    return float(lat), float(lon)


def enu_to_lat_lon_e7(origin: HasOrigin, x_m: float, y_m: float) -> tuple[int, int]:
    """Latitude and longitude [degE7], rounded to nearest, of a local ENU point [m]."""
    lat, lon = enu_to_lat_lon_deg(origin, x_m, y_m)
    return round(lat * _E7), round(lon * _E7)


def lat_lon_e7_to_enu(origin: HasOrigin, lat_e7: int, lon_e7: int) -> tuple[float, float]:
    """Local east, north [m] on the origin's tangent plane of a point given in degE7."""
    e, n = lat_lon_e7_to_enu_many(origin, np.array([lat_e7]), np.array([lon_e7]))
    return float(e[0]), float(n[0])


def lat_lon_e7_to_enu_many(
    origin: HasOrigin, lat_e7: np.ndarray, lon_e7: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """``lat_lon_e7_to_enu`` of many points at once (east [m], north [m] arrays).

    One pymap3d call per iteration for all points (a tour's 33 k position fixes in 0.1 s, not
    4 s); a point stops moving once it is on the plane, so each gets the scalar's numbers.
    """
    lat = np.asarray(lat_e7, dtype=np.int64) / _E7
    lon = np.asarray(lon_e7, dtype=np.int64) / _E7
    h = np.full(lat.shape, float(origin.alt_m))
    # The tangent plane (u = 0) lies above the ellipsoid away from the origin: raise the point
    # along its normal until it is back on the plane (converges to 1e-6 m in a few steps).
    for _ in range(_PLANE_ITERATIONS):
        e, n, u = pymap3d.geodetic2enu(lat, lon, h, origin.lat_deg, origin.lon_deg, origin.alt_m)
        off = np.abs(u) >= _PLANE_TOL_M
        if not off.any():
            break
        h = np.where(off, h - u, h)
    return np.asarray(e, dtype=float), np.asarray(n, dtype=float)
