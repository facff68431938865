"""Aircraft kinematics (paper §III): constant speed, turn-rate limit, roll from turn rate.

Angle conventions are the aviation ones, so the SITL can put them on the wire unchanged
(MAVLink ATTITUDE / GLOBAL_POSITION_INT), while positions stay in the local ENU frame:

- ``heading_rad``: course, clockwise from north (yaw = course, pitch 0). Velocity in ENU is
  ``v·(sin h, cos h)``.
- ``turn_rate_rps``: d(heading)/dt, positive = turning right (clockwise seen from above).
- ``roll_rad``: positive = right wing down. ψ = (π/2)·tanh(2·turn_rate) puts the dorsal axis on
  the side of the turn centre (banked INTO the turn) for either direction: 0 in straight flight,
  ±54.0° at ω = 20 deg/s (tanh(0.698) = 0.603, × 90° = 54.2°).
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

__all__ = ["advance", "dorsal_axis", "roll_rad", "wrap_angle_rad"]

FloatArray = npt.NDArray[np.float64]


def wrap_angle_rad(angle_rad: FloatArray) -> FloatArray:
    """Wrap angles to [-π, π) [rad]."""
    return (angle_rad + math.pi) % (2.0 * math.pi) - math.pi


def roll_rad(turn_rate_rps: FloatArray) -> FloatArray:
    """Roll ψ = (π/2)·tanh(2·turn_rate), turn rate in [rad/s] (paper §III) [rad]."""
    return (0.5 * math.pi) * np.tanh(2.0 * turn_rate_rps)


def dorsal_axis(
    heading_rad: FloatArray, roll: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Unit vector of the aircraft's dorsal (belly-to-back) axis in ENU, eq. (3)'s antenna axis.

    Parameters
    ----------
    heading_rad : ndarray
        Course, clockwise from north [rad].
    roll : ndarray
        Roll, positive right wing down [rad]; pitch is 0.

    Returns
    -------
    (ex, ey, ez) : tuple of ndarray
        Components: the up vector rotated by ψ about the forward axis, so that a right bank tilts
        it toward the right-hand vector (cos h, −sin h, 0).
    """
    s = np.sin(roll)
    return s * np.cos(heading_rad), -s * np.sin(heading_rad), np.cos(roll)


def advance(
    x_m: FloatArray,
    y_m: FloatArray,
    heading_rad: FloatArray,
    turn_rate_rps: FloatArray,
    *,
    speed_mps: FloatArray | float,
    dt_s: float,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """One Euler step: turn first, then fly Δt along the new heading.

    Parameters
    ----------
    x_m, y_m : ndarray
        ENU position [m].
    heading_rad : ndarray
        Course, clockwise from north [rad].
    turn_rate_rps : ndarray
        Commanded turn rate, already limited to ±ω [rad/s].
    speed_mps : float or ndarray
        Constant airspeed v [m/s].
    dt_s : float
        Time step Δt [s].

    Returns
    -------
    (x_m, y_m, heading_rad) : tuple of ndarray
        New position and wrapped heading. Each step covers exactly v·Δt of path, so a loiter at
        ω is a polygon with circumradius v·Δt / (2 sin(ωΔt/2)) (2.8657 m at paper scale, vs
        v/ω = 2.8648 m).
    """
    h = wrap_angle_rad(heading_rad + turn_rate_rps * dt_s)
    step_m = speed_mps * dt_s
    return x_m + step_m * np.sin(h), y_m + step_m * np.cos(h), h
