"""What the operator knows about a mission: frozen specs with their defaults and units.

A mission file (``missions/NAME/mission.yaml``) is loaded into a ``MissionSpec`` by
``ferry_gcs.config.load.load_mission``. Positions are local ENU about ``origin`` [m].
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import StrEnum
from pathlib import Path

import numpy as np
import numpy.typing as npt

from ferry_gcs.learning.config import LearnerConfig

__all__ = [
    "DEFAULT_LOITER_RADIUS_M",
    "Geofence",
    "MissionNode",
    "MissionSpec",
    "Origin",
    "RewardSpec",
    "TourOrder",
    "nearest_neighbour_order",
]

DEFAULT_LOITER_RADIUS_M: float = 1.0 / math.radians(20.0)
"""Paper loiter radius r = v/ω with v = 1 m/s, ω = 20 deg/s [m] (≈ 2.865)."""


class TourOrder(StrEnum):
    """How the tour visits the nodes."""

    GIVEN = "given"
    """In the order the mission lists them."""
    NEAREST = "nearest"
    """Nearest-neighbour from the start point over the assumed positions (docs/MODEL.md
    "Problems")."""


@dataclass(frozen=True, slots=True, kw_only=True)
class Origin:
    """WGS84 origin of the local ENU frame."""

    lat_deg: float
    lon_deg: float
    alt_m: float
    """Altitude of the origin (ground level) above the WGS84 ellipsoid [m]."""


@dataclass(frozen=True, slots=True, kw_only=True)
class MissionNode:
    """A sensor node as the operator believes it to be."""

    id: str
    assumed_position_m: tuple[float, float]
    """Assumed position (x east, y north) [m]; the Reference waypoint and θ_w's start."""
    req_bits: float
    """Data the node must deliver each tour [bit]."""


@dataclass(frozen=True, slots=True, kw_only=True)
class RewardSpec:
    """Parameters of the reward, eq. (7)."""

    rho: float = 3.0
    """Exponent ρ of the overrun penalty max(0, d − d_max)^ρ [-]."""
    node_weights: tuple[float, ...] = ()
    """φ_j per node in mission node order [1/J]; empty = 1 for every node."""


@dataclass(frozen=True, slots=True, kw_only=True)
class Geofence:
    """Where waypoints may lie: inside a polygon and/or within a radius of the origin."""

    polygon_m: tuple[tuple[float, float], ...] = ()
    """Polygon vertices (x, y) [m], in order, not closed; empty = no polygon."""
    max_radius_m: float | None = None
    """Largest distance of a waypoint from the origin [m]; None = no limit."""

    def contains(self, points_m: np.ndarray) -> np.ndarray:
        """Whether each point of shape (..., 2) [m] lies inside the fence (boundary counts)."""
        pts = np.asarray(points_m, dtype=float)
        ok = np.ones(pts.shape[:-1], dtype=bool)
        if self.max_radius_m is not None:
            ok &= np.linalg.norm(pts, axis=-1) <= self.max_radius_m * (1 + 1e-12)
        if self.polygon_m:
            poly = np.asarray(self.polygon_m, dtype=float)
            ok &= _inside_polygon(pts, poly) | (_distance_to_boundary_m(pts, poly) <= 1e-9)
        return ok

    def clamp(self, points_m: npt.ArrayLike) -> np.ndarray:
        """Move every point of shape (..., 2) [m] outside the fence to the nearest point in it.

        With both a polygon and a radius this alternates the two projections (at most 50
        rounds); for a convex polygon that converges to a point of the intersection.
        """
        pts = np.array(points_m, dtype=float)
        for _ in range(50):
            if self.max_radius_m is not None:
                pts = _clamp_radius(pts, self.max_radius_m)
            if self.polygon_m:
                pts = _clamp_polygon(pts, np.asarray(self.polygon_m, dtype=float))
            if bool(np.all(self.contains(pts))):
                break
        return pts


@dataclass(frozen=True, slots=True, kw_only=True)
class MissionSpec:
    """One mission file, resolved and checked. Node tuples are in MISSION node order."""

    version: int = 1
    name: str
    origin: Origin
    altitude_m: float
    """Flight altitude relative to the origin [m] (paper scale: 3)."""
    start_m: tuple[float, float]
    """Tour start a (x, y) [m]."""
    end_m: tuple[float, float]
    """Tour end c (x, y) [m]."""
    nodes: tuple[MissionNode, ...]
    order: TourOrder = TourOrder.GIVEN
    d_max_m: float | None = None
    """Soft range limit of eq. (7) [m]; None = reference_factor × a Reference tour's length."""
    reference_factor: float | None = None
    """d_max = this × the length of one Reference tour flown first (paper: 2.0)."""
    d_hardmax_m: float | None = None
    """Hard range limit: beyond it the tour is aborted to the end point [m]; None = off."""
    loiter_radius_m: float = DEFAULT_LOITER_RADIUS_M
    """Radius of the loiter circle about each waypoint [m]."""
    loiter_clockwise: bool = True
    """Loiter direction (ArduPlane default: clockwise)."""
    acceptance_radius_m: float = 1.0
    """The tour ends within this distance of the end point [m]."""
    reward: RewardSpec = field(default_factory=RewardSpec)
    geofence: Geofence | None = None
    world_path: Path | None = None
    """The default world file (resolved absolute path), or None."""
    learner: LearnerConfig = field(default_factory=LearnerConfig)
    seed: int | None = None

    @property
    def node_ids(self) -> tuple[str, ...]:
        """Node ids in mission order."""
        return tuple(n.id for n in self.nodes)

    @property
    def node_weights(self) -> tuple[float, ...]:
        """φ_j per node in mission order (1 where the mission gives none)."""
        return self.reward.node_weights or (1.0,) * len(self.nodes)

    @property
    def tour_order(self) -> tuple[int, ...]:
        """Mission node indices in the order the tour visits them."""
        if self.order is TourOrder.NEAREST:
            return nearest_neighbour_order(self.start_m, [n.assumed_position_m for n in self.nodes])
        return tuple(range(len(self.nodes)))


def nearest_neighbour_order(
    start_m: tuple[float, float], positions_m: list[tuple[float, float]]
) -> tuple[int, ...]:
    """Greedy nearest-neighbour visiting order from ``start_m`` over ``positions_m`` [m].

    Ties go to the lower index, so the order is deterministic.
    """
    left = list(range(len(positions_m)))
    here = np.asarray(start_m, dtype=float)
    order: list[int] = []
    while left:
        dists_m = [float(np.hypot(*(np.asarray(positions_m[i]) - here))) for i in left]
        nxt = left.pop(int(np.argmin(dists_m)))
        order.append(nxt)
        here = np.asarray(positions_m[nxt], dtype=float)
    return tuple(order)


def _inside_polygon(pts: np.ndarray, poly: np.ndarray) -> np.ndarray:
    """Even-odd ray casting along +x; shape (..., 2) -> (...)."""
    x, y = pts[..., 0, None], pts[..., 1, None]
    x0, y0 = poly[:, 0], poly[:, 1]
    x1, y1 = np.roll(x0, -1), np.roll(y0, -1)
    straddles = (y0 > y) != (y1 > y)
    with np.errstate(divide="ignore", invalid="ignore"):
        x_cross = x0 + (y - y0) * (x1 - x0) / (y1 - y0)
    return np.sum(straddles & (x < x_cross), axis=-1) % 2 == 1


def _nearest_on_boundary(pts: np.ndarray, poly: np.ndarray) -> np.ndarray:
    """The closest point of the polygon's edges to each point; shape (..., 2)."""
    a = poly
    b = np.roll(poly, -1, axis=0)
    ab = b - a
    t = np.einsum("...ek,ek->...e", pts[..., None, :] - a, ab) / np.sum(ab * ab, axis=-1)
    foot = a + np.clip(t, 0.0, 1.0)[..., None] * ab
    d2 = np.sum((foot - pts[..., None, :]) ** 2, axis=-1)
    idx = np.argmin(d2, axis=-1)
    return np.take_along_axis(foot, idx[..., None, None], axis=-2)[..., 0, :]


def _distance_to_boundary_m(pts: np.ndarray, poly: np.ndarray) -> np.ndarray:
    return np.linalg.norm(_nearest_on_boundary(pts, poly) - pts, axis=-1)


def _clamp_polygon(pts: np.ndarray, poly: np.ndarray) -> np.ndarray:
    inside = _inside_polygon(pts, poly)
    return np.where(inside[..., None], pts, _nearest_on_boundary(pts, poly))


def _clamp_radius(pts: np.ndarray, radius_m: float) -> np.ndarray:
    r_m = np.linalg.norm(pts, axis=-1, keepdims=True)
    scale = np.where(r_m > radius_m, radius_m / np.maximum(r_m, 1e-300), 1.0)
    return pts * scale
