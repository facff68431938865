"""Local ENU [m] <-> WGS84 degE7 at the SITL's MAVLink edge (pymap3d, as ``ferry_gcs/geo.py``).

The SITL's home is the mission origin: item 0, HOME_POSITION and the ENU frame the world's
positions live in. Both sides use the same pymap3d transforms, so a waypoint decoded here from a
mission item's degE7 is the GCS's waypoint to within the 1e-7 deg rounding (about 1 cm).
"""

from __future__ import annotations

from dataclasses import dataclass

import pymap3d

__all__ = ["DEFAULT_ORIGIN", "Origin"]


@dataclass(frozen=True, slots=True, kw_only=True)
class Origin:
    """WGS84 origin of the local ENU frame; ``alt_m`` is ground level above the ellipsoid."""

    lat_deg: float
    lon_deg: float
    alt_m: float = 0.0

    def to_e7(self, east_m: float, north_m: float) -> tuple[int, int]:
        """Lat/lon [degE7] of a local point at ground level, rounded to the nearest integer."""
        lat, lon, _ = pymap3d.enu2geodetic(
            east_m, north_m, 0.0, self.lat_deg, self.lon_deg, self.alt_m
        )
        return int(round(float(lat) * 1e7)), int(round(float(lon) * 1e7))

    def from_e7(self, lat_e7: int, lon_e7: int) -> tuple[float, float]:
        """Local (east, north) [m] of a lat/lon [degE7], projected on the origin's ground plane."""
        e, n, _ = pymap3d.geodetic2enu(
            lat_e7 * 1e-7, lon_e7 * 1e-7, self.alt_m, self.lat_deg, self.lon_deg, self.alt_m
        )
        return float(e), float(n)

    @property
    def lat_e7(self) -> int:
        """Origin latitude [degE7]."""
        return int(round(self.lat_deg * 1e7))

    @property
    def lon_e7(self) -> int:
        """Origin longitude [degE7]."""
        return int(round(self.lon_deg * 1e7))

    @classmethod
    def parse(cls, text: str) -> Origin:
        """``"LAT,LON[,ALT]"`` in degrees and metres; raises ValueError."""
        parts = [float(p) for p in text.split(",")]
        if len(parts) not in (2, 3) or not (-90 <= parts[0] <= 90 and -180 <= parts[1] <= 180):
            raise ValueError(f"expected LAT,LON[,ALT] in range, got {text!r}")
        return cls(lat_deg=parts[0], lon_deg=parts[1], alt_m=parts[2] if len(parts) == 3 else 0.0)


DEFAULT_ORIGIN = Origin(lat_deg=-35.3632621, lon_deg=149.1652374, alt_m=584.0)
"""ArduPilot SITL's default home (CMAC, Canberra), used when neither world nor flag gives one."""
