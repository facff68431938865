"""Geofence: containment and clamping, against hand-placed points."""

from __future__ import annotations

import numpy as np

from ferry_gcs.config import Geofence

SQUARE = ((0.0, 0.0), (10.0, 0.0), (10.0, 10.0), (0.0, 10.0))
# An L shape: the square minus its top-right quarter (non-convex).
ELL = ((0.0, 0.0), (10.0, 0.0), (10.0, 5.0), (5.0, 5.0), (5.0, 10.0), (0.0, 10.0))


def test_contains_polygon_radius_and_boundary() -> None:
    fence = Geofence(polygon_m=SQUARE)
    pts = np.array([[5.0, 5.0], [10.0, 5.0], [11.0, 5.0], [-0.1, 0.0]])
    assert fence.contains(pts).tolist() == [True, True, False, False]
    ell = Geofence(polygon_m=ELL)
    notch_and_arms = np.array([[7.0, 7.0], [2.0, 7.0], [7.0, 2.0]])
    assert ell.contains(notch_and_arms).tolist() == [False, True, True]
    disc = Geofence(max_radius_m=5.0)
    assert disc.contains(np.array([[3.0, 4.0], [3.0, 4.1]])).tolist() == [True, False]


def test_clamp_projects_to_the_nearest_point() -> None:
    fence = Geofence(polygon_m=SQUARE)
    pts = np.array([[5.0, 5.0], [15.0, 5.0], [-3.0, -4.0], [12.0, 13.0]])
    expected = [[5.0, 5.0], [10.0, 5.0], [0.0, 0.0], [10.0, 10.0]]
    np.testing.assert_allclose(fence.clamp(pts), expected)
    # Inside the L's notch at (8, 6): nearest boundary point is on the edge y = 5 -> (8, 5).
    np.testing.assert_allclose(Geofence(polygon_m=ELL).clamp(np.array([[8.0, 6.0]])), [[8.0, 5.0]])
    # A radius alone scales the point back onto the circle: (6, 8) has |.| = 10 -> (3, 4).
    np.testing.assert_allclose(Geofence(max_radius_m=5.0).clamp(np.array([6.0, 8.0])), [3.0, 4.0])


def test_clamp_with_both_lands_in_the_intersection() -> None:
    fence = Geofence(polygon_m=SQUARE, max_radius_m=8.0)
    rng = np.random.default_rng(3)
    pts = rng.uniform(-30.0, 30.0, size=(200, 2))
    clamped = fence.clamp(pts)
    assert fence.contains(clamped).all()
    inside = fence.contains(pts)
    np.testing.assert_array_equal(clamped[inside], pts[inside])  # points inside stay put
