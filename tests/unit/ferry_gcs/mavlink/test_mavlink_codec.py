"""Tour <-> MISSION_ITEM_INT: layout, golden degE7, the 1 cm round trip, ArduPilot home."""

from __future__ import annotations

import math
from dataclasses import replace

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ferry_gcs.geo import GeoOrigin
from ferry_gcs.mavlink.codec import MissionTour, items_to_tour, mismatches, tour_to_items

A_M = 6378137.0
EQUATOR = GeoOrigin(lat_deg=0.0, lon_deg=0.0, alt_m=0.0)
BRISBANE = GeoOrigin(lat_deg=-27.4698, lon_deg=153.0251, alt_m=100.0)


def _tour(**kw) -> MissionTour:
    base = dict(
        origin=BRISBANE,
        start_m=(-20.0, 0.0),
        waypoints_m=((1.0, -2.0), (12.5, 7.0)),
        end_m=(20.0, 0.0),
        loiter_radius_m=2.865,
        altitude_m=3.0,
    )
    return MissionTour(**{**base, **kw})


def test_layout_home_a_loiters_c() -> None:
    items = tour_to_items(_tour(clockwise=False))
    assert [i.seq for i in items] == [0, 1, 2, 3, 4]
    assert [i.command for i in items] == [16, 16, 17, 17, 16]
    assert {i.frame for i in items} == {6}
    assert [i.param3 for i in items] == [0.0, 0.0, -2.865, -2.865, 0.0]  # CCW: negative
    assert [i.z for i in items] == [0.0, 3.0, 3.0, 3.0, 3.0]
    assert (items[0].x, items[0].y) == (-274698000, 1530251000)  # home = origin
    assert all(i.autocontinue == 1 and i.current == 0 for i in items)


def test_golden_degE7_at_the_equator() -> None:
    # East by a*tan(1e-3 deg) on the tangent plane is exactly 1e-3 deg = 10000 degE7 of lon.
    east_m = A_M * math.tan(math.radians(1e-3))
    items = tour_to_items(_tour(origin=EQUATOR, start_m=(east_m, 0.0), waypoints_m=((0, 0),)))
    assert (items[1].x, items[1].y) == (0, 10000)


def test_decode_ignores_what_arduPilot_puts_at_seq_0() -> None:
    tour = _tour()
    items = list(tour_to_items(tour))
    items[0] = replace(items[0], frame=0, x=-274000000, y=1530000000, z=612.3)
    back = items_to_tour(items, origin=BRISBANE)
    for got, want in zip(back.waypoints_m, tour.waypoints_m, strict=True):
        assert math.dist(got, want) < 0.01
    assert mismatches(tour_to_items(tour), items) == []


@pytest.mark.parametrize(
    "seq, change, match",
    [
        (2, {"command": 18}, "item 2: expected NAV_LOITER_UNLIM"),
        (1, {"command": 17}, "first and last items must be NAV_WAYPOINT"),
        (3, {"frame": 5}, "item 3: frame 5"),
        (3, {"param3": 5.0}, "disagree on radius"),
        (3, {"param3": -2.865}, "disagree on radius/direction"),
        (4, {"z": 4.0}, "disagree on altitude"),
    ],
)
def test_decode_refuses_what_is_not_a_tour(seq, change, match) -> None:
    items = list(tour_to_items(_tour()))
    items[seq] = replace(items[seq], **change)
    with pytest.raises(ValueError, match=match):
        items_to_tour(items, origin=BRISBANE)


def test_mismatches_name_the_item_and_field() -> None:
    sent = tour_to_items(_tour())
    got = list(sent)
    got[2] = replace(got[2], x=got[2].x + 1)  # truncation by one degE7: tolerated
    assert mismatches(sent, got) == []
    got[2] = replace(got[2], x=got[2].x + 1, param3=3.0)
    got[4] = replace(got[4], z=3.5)
    assert mismatches(sent, got) == [
        f"item 2 x: sent {sent[2].x}, got {sent[2].x + 2}",
        "item 2 param3: sent 2.865, got 3.0",
        "item 4 z: sent 3.0, got 3.5",
    ]
    assert mismatches(sent, got, param_tol=0.5, e7_tol=2, z_tol_m=0.5) == []
    assert mismatches(sent, sent[:-1]) == ["item count: sent 5, vehicle holds 4"]


def test_tour_validation() -> None:
    with pytest.raises(ValueError, match="loiter_radius_m"):
        _tour(loiter_radius_m=0.0)
    with pytest.raises(ValueError, match="altitude_m"):
        _tour(altitude_m=math.nan)


_xy = st.tuples(st.floats(-5000, 5000), st.floats(-5000, 5000))


@settings(deadline=None, derandomize=True, max_examples=150)
@given(
    lat=st.floats(-80, 80),
    lon=st.floats(-179, 179),
    a=_xy,
    c=_xy,
    wps=st.lists(_xy, min_size=1, max_size=6),
    r=st.floats(0.5, 300),
    alt=st.floats(1, 500),
    cw=st.booleans(),
)
def test_roundtrip_within_one_centimetre(lat, lon, a, c, wps, r, alt, cw) -> None:
    origin = GeoOrigin(lat_deg=lat, lon_deg=lon, alt_m=50.0)
    tour = MissionTour(
        origin=origin,
        start_m=a,
        waypoints_m=tuple(wps),
        end_m=c,
        loiter_radius_m=r,
        altitude_m=alt,
        clockwise=cw,
    )
    back = items_to_tour(tour_to_items(tour), origin=origin)
    assert (back.clockwise, back.loiter_radius_m, back.altitude_m) == (cw, r, alt)
    assert len(back.waypoints_m) == len(wps)
    for got, want in zip((back.start_m, *back.waypoints_m, back.end_m), (a, *wps, c), strict=True):
        assert math.dist(got, want) < 0.01
