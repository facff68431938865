"""Autopilot guidance primitives (paper §III, docs/MODEL.md "Tours and autopilots").

Each returns a turn-rate command [rad/s] (positive = right, clockwise) already limited to ±ω.
The controller is "reach the desired course as fast as the limit allows": the command is the
wrapped course error divided by Δt, clipped to ±ω. All functions are elementwise over lanes.

- :func:`loiter_approach_turn_rate_rps`: fly toward the tangent of the radius-r circle about a
  point, joining it in the loiter direction.
- :func:`loiter_turn_rate_rps`: on the circle, turn at ±ω.
- :func:`on_circle`: arrival test (within ``r + v·Δt/2`` of the centre; latched by the caller).
- :func:`goto_turn_rate_rps`: fly to a point, with the end-point guard: while the point lies
  inside the current turn circle fly straight (enter below ``r + 0.25``, leave above ``r + 1.5``
  at paper scale; both margins scale with r), else a discrete aircraft can orbit it forever.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from sitl_sim.core.kinematics import wrap_angle_rad

__all__ = [
    "GUARD_ENTER_FRAC",
    "GUARD_LEAVE_FRAC",
    "goto_turn_rate_rps",
    "loiter_approach_turn_rate_rps",
    "loiter_turn_rate_rps",
    "on_circle",
]

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]

_R_PAPER_M = 1.0 / np.radians(20.0)
GUARD_ENTER_FRAC = 0.25 / _R_PAPER_M
"""Guard entry margin as a fraction of r: 0.25 m at paper scale (r = 2.865 m) [-]."""
GUARD_LEAVE_FRAC = 1.5 / _R_PAPER_M
"""Guard exit margin as a fraction of r: 1.5 m at paper scale [-]."""


def _bearing_rad(
    x_m: FloatArray, y_m: FloatArray, tx_m: FloatArray, ty_m: FloatArray
) -> FloatArray:
    """Compass bearing (clockwise from north) from (x, y) to (tx, ty) [rad]."""
    return np.arctan2(tx_m - x_m, ty_m - y_m)


def _steer(
    desired_rad: FloatArray, heading_rad: FloatArray, omega_rps: FloatArray | float, dt_s: float
) -> FloatArray:
    rate = wrap_angle_rad(desired_rad - heading_rad) / dt_s
    return np.minimum(np.maximum(rate, -omega_rps), omega_rps)


def loiter_approach_turn_rate_rps(
    x_m: FloatArray,
    y_m: FloatArray,
    heading_rad: FloatArray,
    cx_m: FloatArray,
    cy_m: FloatArray,
    *,
    radius_m: FloatArray | float,
    direction: FloatArray | float,
    omega_rps: FloatArray | float,
    dt_s: float,
) -> FloatArray:
    """Turn rate toward the tangent of the circle of radius r about (cx, cy).

    Parameters
    ----------
    x_m, y_m, heading_rad : ndarray
        Aircraft position [m] and course (clockwise from north) [rad].
    cx_m, cy_m : ndarray
        Circle centre (the waypoint) [m].
    radius_m : float or ndarray
        Loiter radius r [m].
    direction : float or ndarray
        +1 clockwise loiter (centre on the right), −1 counter-clockwise.
    omega_rps : float or ndarray
        Turn-rate limit ω [rad/s].
    dt_s : float
        Time step Δt [s].

    Returns
    -------
    ndarray
        Turn-rate command [rad/s]. Aims at the tangent point: bearing − direction·asin(r/D);
        inside the circle (D <= r) it aims perpendicular to the radius, along the loiter.
    """
    dist_m = np.hypot(cx_m - x_m, cy_m - y_m)
    offset = np.arcsin(np.minimum(radius_m / np.maximum(dist_m, 1e-12), 1.0))
    desired = _bearing_rad(x_m, y_m, cx_m, cy_m) - direction * offset
    return _steer(desired, heading_rad, omega_rps, dt_s)


def loiter_turn_rate_rps(
    direction: FloatArray | float, omega_rps: FloatArray | float
) -> FloatArray:
    """Turn rate on the loiter circle: ±ω in the loiter direction [rad/s]."""
    return np.asarray(direction * omega_rps, dtype=np.float64)


def on_circle(
    x_m: FloatArray,
    y_m: FloatArray,
    cx_m: FloatArray,
    cy_m: FloatArray,
    *,
    radius_m: FloatArray | float,
    step_m: FloatArray | float,
) -> BoolArray:
    """Arrival on the loiter circle: within r + v·Δt/2 of its centre.

    The approach follows the tangent line, whose closest step to the circle is within half a step
    of the tangent point, i.e. D − r <= (v·Δt/2)²/(2r) << v·Δt/2; starting inside counts too.
    """
    return np.hypot(cx_m - x_m, cy_m - y_m) <= radius_m + 0.5 * step_m


def goto_turn_rate_rps(
    x_m: FloatArray,
    y_m: FloatArray,
    heading_rad: FloatArray,
    tx_m: FloatArray,
    ty_m: FloatArray,
    guard: BoolArray,
    *,
    radius_m: FloatArray | float,
    omega_rps: FloatArray | float,
    dt_s: float,
) -> tuple[FloatArray, BoolArray]:
    """Turn rate to fly to (tx, ty), with the hysteresis guard against orbiting it.

    Parameters
    ----------
    x_m, y_m, heading_rad : ndarray
        Aircraft position [m] and course [rad].
    tx_m, ty_m : ndarray
        Target point (the tour end c) [m].
    guard : ndarray of bool
        Guard state from the previous step (False at the start of the leg).
    radius_m, omega_rps, dt_s
        Minimum turn radius r [m], turn-rate limit ω [rad/s], time step [s].

    Returns
    -------
    (turn_rate_rps, guard) : tuple of ndarray
        Command (0 while guarded) and the new guard state. The turn circle is the one on the
        side the aircraft would turn toward; the guard engages when the target is closer than
        r·(1 + GUARD_ENTER_FRAC) to its centre and releases beyond r·(1 + GUARD_LEAVE_FRAC).
    """
    error = wrap_angle_rad(_bearing_rad(x_m, y_m, tx_m, ty_m) - heading_rad)
    side = np.where(error >= 0.0, 1.0, -1.0)
    # Right-hand vector of a clockwise-from-north heading is (cos h, −sin h).
    ox_m = x_m + side * radius_m * np.cos(heading_rad)
    oy_m = y_m - side * radius_m * np.sin(heading_rad)
    gap_m = np.hypot(tx_m - ox_m, ty_m - oy_m)
    guard = np.where(
        guard,
        gap_m < radius_m * (1.0 + GUARD_LEAVE_FRAC),
        gap_m < radius_m * (1.0 + GUARD_ENTER_FRAC),
    )
    turn = np.minimum(np.maximum(error / dt_s, -omega_rps), omega_rps)
    return np.where(guard, 0.0, turn), guard
