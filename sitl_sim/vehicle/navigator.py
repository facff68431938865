"""One-lane guidance for mission items that are not a ferry tour, built on the core primitives.

A ferry tour in serve mode is flown by ``sitl_sim.core``'s tour step API (``tourflight``).
Everything else the autopilot can be asked to fly (generic waypoints, NAV_LOITER_TURNS/TIME, the
circle about home after a tour, RTL and LOITER modes, a tour whose loiters wait for an external
release) is stepped here with the same core guidance and kinematics, one lane at a time. Angles
follow ``sitl_sim.core.kinematics``: heading clockwise from north, turn rate + = right.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
import numpy.typing as npt

from sitl_sim.core import guidance, kinematics
from sitl_sim.core.spec import AircraftSpec

__all__ = ["Pose", "circle_step", "goto_step", "scalar_lane"]


def scalar_lane(value: float) -> npt.NDArray[np.float64]:
    """``value`` as a 0-d float64 array: the core's elementwise primitives take arrays, and one
    lane is a 0-d array (the same arithmetic as on a numpy scalar)."""
    return np.asarray(value, dtype=np.float64)


@dataclass(frozen=True, slots=True, kw_only=True)
class Pose:
    """Aircraft state in the local ENU frame."""

    x_m: float
    y_m: float
    heading_rad: float
    """Course, clockwise from north [rad]."""
    turn_rate_rps: float = 0.0
    """Turn rate of the last step, + = right [rad/s]."""
    guard: bool = False
    """The core's end-point guard state of the current goto leg."""
    on_circle: bool = False
    """Latched arrival on the current loiter circle."""
    speed_mps: float = 1.0

    @property
    def roll_rad(self) -> float:
        """Bank angle of the last step [rad], positive right wing down."""
        return float(kinematics.roll_rad(scalar_lane(self.turn_rate_rps)))


def _move(
    pose: Pose, rate_rps: float, spec: AircraftSpec, *, guard: bool, on_circle: bool | None = None
) -> Pose:
    x, y, h = kinematics.advance(
        scalar_lane(pose.x_m),
        scalar_lane(pose.y_m),
        scalar_lane(pose.heading_rad),
        scalar_lane(rate_rps),
        speed_mps=pose.speed_mps,
        dt_s=spec.dt_s,
    )
    return replace(
        pose,
        x_m=float(x),
        y_m=float(y),
        heading_rad=float(h),
        turn_rate_rps=float(rate_rps),
        guard=guard,
        on_circle=pose.on_circle if on_circle is None else on_circle,
    )


def goto_step(
    pose: Pose, target_m: tuple[float, float], spec: AircraftSpec, *, acceptance_m: float
) -> tuple[Pose, bool]:
    """One Δt toward ``target_m``; returns the new pose and whether it is now within reach."""
    rate, guard = guidance.goto_turn_rate_rps(
        scalar_lane(pose.x_m),
        scalar_lane(pose.y_m),
        scalar_lane(pose.heading_rad),
        scalar_lane(target_m[0]),
        scalar_lane(target_m[1]),
        np.asarray(pose.guard, dtype=np.bool_),
        radius_m=pose.speed_mps / spec.max_turn_rate_rps,
        omega_rps=spec.max_turn_rate_rps,
        dt_s=spec.dt_s,
    )
    new = _move(pose, float(rate), spec, guard=bool(guard), on_circle=False)
    return new, math.hypot(target_m[0] - new.x_m, target_m[1] - new.y_m) <= acceptance_m


def circle_step(
    pose: Pose,
    centre_m: tuple[float, float],
    radius_m: float,
    *,
    clockwise: bool,
    spec: AircraftSpec,
) -> Pose:
    """One Δt joining or holding a loiter circle about ``centre_m``.

    At the minimum radius r the aircraft turns at ω once on the circle, as in a tour. A larger
    radius cannot be held by turning at ω, so the tangent law keeps steering along it.
    """
    r_min_m = pose.speed_mps / spec.max_turn_rate_rps
    radius_m = max(abs(radius_m), r_min_m)
    direction = 1.0 if clockwise else -1.0
    if pose.on_circle and radius_m <= 1.01 * r_min_m:
        rate = float(guidance.loiter_turn_rate_rps(direction, spec.max_turn_rate_rps))
    else:
        rate = float(
            guidance.loiter_approach_turn_rate_rps(
                scalar_lane(pose.x_m),
                scalar_lane(pose.y_m),
                scalar_lane(pose.heading_rad),
                scalar_lane(centre_m[0]),
                scalar_lane(centre_m[1]),
                radius_m=radius_m,
                direction=direction,
                omega_rps=spec.max_turn_rate_rps,
                dt_s=spec.dt_s,
            )
        )
    new = _move(pose, rate, spec, guard=False)
    arrived = bool(
        guidance.on_circle(
            scalar_lane(new.x_m),
            scalar_lane(new.y_m),
            scalar_lane(centre_m[0]),
            scalar_lane(centre_m[1]),
            radius_m=radius_m,
            step_m=pose.speed_mps * spec.dt_s,
        )
    )
    return replace(new, on_circle=pose.on_circle or arrived)
