"""ferry_gcs.geo against closed-form WGS84 points, and the ENU round trip."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ferry_gcs.geo import GeoOrigin, enu_to_lat_lon_deg, enu_to_lat_lon_e7, lat_lon_e7_to_enu

A_M = 6378137.0  # WGS84 semi-major axis
F = 1 / 298.257223563  # WGS84 flattening
E2 = F * (2 - F)  # first eccentricity squared
EQUATOR = GeoOrigin(lat_deg=0.0, lon_deg=0.0, alt_m=0.0)


def test_one_degree_east_on_the_equator_plane() -> None:
    # At lat 0 the normal at lon 1 deg lies in the equator plane; the point of the origin's
    # tangent plane (x_ecef = a) on it is at east = a * tan(1 deg).
    east_m = A_M * math.tan(math.radians(1.0))
    assert east_m == pytest.approx(111330.795, abs=1e-3)  # sanity: ~111 km per degree
    assert lat_lon_e7_to_enu(EQUATOR, 0, 10_000_000) == pytest.approx((east_m, 0.0), abs=1e-6)
    assert enu_to_lat_lon_e7(EQUATOR, east_m, 0.0) == (0, 10_000_000)


def test_one_degree_north_from_the_equator() -> None:
    # Geodetic (phi, 0, h): x = (N + h) cos phi, z = (N (1 - e2) + h) sin phi, N = a/sqrt(1 -
    # e2 sin^2 phi). On the tangent plane x = a, so N + h = a / cos phi and
    # north = z = (a / cos phi - N e2) sin phi.
    phi = math.radians(1.0)
    n_m = A_M / math.sqrt(1 - E2 * math.sin(phi) ** 2)
    north_m = (A_M / math.cos(phi) - n_m * E2) * math.sin(phi)
    assert north_m == pytest.approx(110585.618, abs=1e-3)
    assert lat_lon_e7_to_enu(EQUATOR, 10_000_000, 0) == pytest.approx((0.0, north_m), abs=1e-6)
    lat, lon = enu_to_lat_lon_deg(EQUATOR, 0.0, north_m)
    assert (lat, lon) == pytest.approx((1.0, 0.0), abs=1e-12)


def test_rounding_is_to_nearest_degE7() -> None:
    # 1e-7 deg of longitude at the equator on the tangent plane is a*tan(1e-7 deg) = 1.1132 cm.
    step_m = A_M * math.tan(math.radians(1e-7))
    assert enu_to_lat_lon_e7(EQUATOR, 0.49 * step_m, 0.0) == (0, 0)
    assert enu_to_lat_lon_e7(EQUATOR, 0.51 * step_m, 0.0) == (0, 1)
    assert enu_to_lat_lon_e7(EQUATOR, -0.51 * step_m, 0.0) == (0, -1)


def test_origin_maps_to_itself() -> None:
    brisbane = GeoOrigin(lat_deg=-27.4698, lon_deg=153.0251, alt_m=100.0)
    assert enu_to_lat_lon_e7(brisbane, 0.0, 0.0) == (-274698000, 1530251000)
    assert lat_lon_e7_to_enu(brisbane, -274698000, 1530251000) == pytest.approx((0, 0), abs=1e-9)


def test_origin_must_be_on_the_globe() -> None:
    with pytest.raises(ValueError, match="not on the globe"):
        GeoOrigin(lat_deg=91.0, lon_deg=0.0)


@settings(deadline=None, derandomize=True, max_examples=200)
@given(
    lat=st.floats(-80, 80),
    lon=st.floats(-179, 179),
    alt=st.floats(-100, 3000),
    x=st.floats(-5000, 5000),
    y=st.floats(-5000, 5000),
)
def test_roundtrip_within_degE7_rounding(lat, lon, alt, x, y) -> None:
    origin = GeoOrigin(lat_deg=lat, lon_deg=lon, alt_m=alt)
    back = lat_lon_e7_to_enu(origin, *enu_to_lat_lon_e7(origin, x, y))
    # Half a degE7 step is <= 0.56 cm of latitude and of longitude (less off the equator).
    assert math.dist(back, (x, y)) < 0.01
