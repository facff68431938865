"""One tour of the sensor field stepped against an external aircraft's telemetry, sans-I/O.

``ferry-sitl field`` does not fly: the autopilot reports its pose (GLOBAL_POSITION_INT +
ATTITUDE) and its current item (MISSION_CURRENT). A ``FieldTour`` turns that stream into the
core's field steps (``sitl_sim.core.field.step_field``) on the world's grid t0 + k·Δt:

- the pose at each grid time is interpolated linearly between the two telemetry samples around
  it (heading along the shorter arc), or held at the last sample when the grid time lies past it
  by at most ``_SLACK_S`` (the 1 ms resolution of ``time_boot_ms``);
- d, the distance flown (the report's length and the failsafe's range), is what the aircraft
  really flew: the sum of the horizontal distances between consecutive grid poses. A real
  aircraft's ground speed is not the world's v (ArduPlane holds an equivalent airspeed, wind
  adds to it), so d = v·t would not be its range. Against the bundled SITL, whose steps are
  the grid, this is the core's v·Δt per step up to the chord of a circle step and the degE7
  rounding of the positions (docs/MODEL.md);
- the on-circle latch of a NAV_LOITER_UNLIM follows the autopilot: after the item became
  current, the first grid pose within radius + v·Δt/2 of its centre (``guidance.on_circle``,
  the core's test, which the paper kinematics always meet), or, the first of two consecutive
  grid poses within ``WIDE_CIRCLE`` × radius of the centre whose distance to it changes by
  less than ``SETTLED_RADIAL`` × v: the aircraft is circling the centre on whatever circle it
  really flies (ArduPlane flies a commanded 51 m at 18 m/s on ≈ 76 m, docs/MODEL.md);
- release: on the circle with the assigned node's data all in, the loiter is to be left
  (the caller sends DO_SET_MISSION_CURRENT seq + 1);
- d > d_hardmax: the tour is aborted toward c (the caller sets the last item current), as the
  core's step 3; more than ``max_steps`` steps: aborted, as ``fly_tours``' cap.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import numpy as np

from sitl_sim.core import field, guidance
from sitl_sim.core.spec import World
from sitl_sim.core.tour import ServiceMode, TourPlan
from sitl_sim.vehicle.navigator import scalar_lane
from sitl_sim.vehicle.radio import (
    FLAG_ABORTED,
    FLAG_COMPLETE,
    FLAG_FAILSAFE,
    RadioTourReport,
    node_reports,
)

__all__ = ["SETTLED_RADIAL", "WIDE_CIRCLE", "FieldTour", "Loiter", "PoseSample", "interpolate"]

log = logging.getLogger(__name__)

_SLACK_S = 0.0015
"""A grid time this close past the newest sample is stepped with that sample [s]."""
WIDE_CIRCLE = 2.0
"""A loiter is joined on a circle of at most this many commanded radii (ArduPlane: ≈ 1.5)."""
SETTLED_RADIAL = 0.1
"""Circling: the distance to the centre changes by less than this × v per unit time. On the
paper kinematics' tangent approach that happens only within 1.005 r, after the exact latch."""


@dataclass(frozen=True, slots=True, kw_only=True)
class PoseSample:
    """The aircraft at one telemetry time: ENU [m], course clockwise from north and roll [rad]."""

    time_s: float
    x_m: float
    y_m: float
    z_m: float
    heading_rad: float
    roll_rad: float


@dataclass(frozen=True, slots=True, kw_only=True)
class Loiter:
    """A NAV_LOITER_UNLIM of the mission: its centre [m], circle radius [m] and assigned node."""

    centre_m: tuple[float, float]
    radius_m: float
    node: int


def interpolate(a: PoseSample, b: PoseSample, t_s: float) -> PoseSample:
    """Pose at ``t_s`` on the segment a -> b (clamped to its ends)."""
    span_s = b.time_s - a.time_s
    w = 1.0 if span_s <= 0.0 else min(max((t_s - a.time_s) / span_s, 0.0), 1.0)
    if w == 1.0:
        return b
    turn = math.remainder(b.heading_rad - a.heading_rad, 2.0 * math.pi)
    return PoseSample(
        time_s=t_s,
        x_m=a.x_m + w * (b.x_m - a.x_m),
        y_m=a.y_m + w * (b.y_m - a.y_m),
        z_m=a.z_m + w * (b.z_m - a.z_m),
        heading_rad=a.heading_rad + w * turn,
        roll_rad=a.roll_rad + w * (b.roll_rad - a.roll_rad),
    )


class FieldTour:
    """The field of one tour, stepped from telemetry.

    Parameters
    ----------
    world : World
        The truth (nodes, radio, aircraft v and Δt); requirements already from REQj.
    plan : TourPlan
        Power policies, service mode and d_max / d_hardmax (its waypoints are not flown here).
    loiters : dict
        Mission seq -> ``Loiter`` for every NAV_LOITER_UNLIM.
    rng : numpy.random.Generator
        ``default_rng([seed, tour_id])``, the same draws as the serve-mode tour.
    anchor : PoseSample
        The pose at a, the grid's t0.
    seq : int
        The item current when the tour starts (the first after a).
    """

    def __init__(
        self,
        world: World,
        plan: TourPlan,
        *,
        loiters: dict[int, Loiter],
        rng: np.random.Generator,
        anchor: PoseSample,
        seq: int,
        tour_id: int,
        max_steps: int,
    ) -> None:
        lanes = field.field_lanes(
            [world], [plan], learning=[plan.mode == ServiceMode.LEARNING], d_max_m=[plan.d_max_m]
        )
        self._rngs = (rng,)
        self.state = field.start_field(lanes, rngs=self._rngs)
        self.tour_id = tour_id
        self.steps = 0
        self.flown_m = 0.0
        self.seq = seq
        self.on_circle = False
        self._settled_steps = 0
        self._last_dist_m: float | None = None
        self.aborted = False
        self.reached_end = False
        self._loiters = loiters
        self._released: set[int] = set()
        self._v_mps = world.aircraft.speed_mps
        self._dt_s = world.aircraft.dt_s
        self._hardmax_m = plan.d_hardmax_m
        self._d_max_m = plan.d_max_m
        self._max_steps = max_steps
        self._t0_s = anchor.time_s
        self._last = anchor
        self._last_grid = anchor

    @property
    def next_time_s(self) -> float:
        """Grid time of the next step [s]."""
        return self._t0_s + (self.steps + 1) * self._dt_s

    def set_item(self, seq: int) -> None:
        """The autopilot's current item changed (MISSION_CURRENT): a new leg, a new latch."""
        if seq != self.seq:
            self.seq = seq
            self.on_circle = False
            self._settled_steps = 0
            self._last_dist_m = None

    def advance(self, sample: PoseSample) -> list[str]:
        """Step every grid time the new sample covers; returns what the caller must do.

        ``"release"``: leave the current loiter (its node's data are in); ``"abort"``: d_hardmax
        exceeded, go to c; ``"cap"``: the step cap was hit (the tour is over, aborted).
        """
        actions: list[str] = []
        while self.next_time_s <= sample.time_s + _SLACK_S and "cap" not in actions:
            pose = interpolate(self._last, sample, self.next_time_s)
            actions += self._step(pose)
        self._last = sample
        return actions

    def replace_last(self, sample: PoseSample) -> None:
        """The aircraft is at ``sample`` at the time of the last sample: interpolate from here."""
        self._last = sample

    def _step(self, pose: PoseSample) -> list[str]:
        if self.steps >= self._max_steps:
            self.aborted = True
            return ["cap"]
        self.steps += 1
        self.flown_m += math.hypot(pose.x_m - self._last_grid.x_m, pose.y_m - self._last_grid.y_m)
        self._last_grid = pose
        actions: list[str] = []
        if not self.aborted and self.flown_m > self._hardmax_m:
            self.aborted = True
            actions.append("abort")
        loiter = None if self.aborted else self._loiters.get(self.seq)
        step_m = self._v_mps * self._dt_s
        if loiter is not None and not self.on_circle:
            self.on_circle = bool(
                guidance.on_circle(
                    scalar_lane(pose.x_m),
                    scalar_lane(pose.y_m),
                    scalar_lane(loiter.centre_m[0]),
                    scalar_lane(loiter.centre_m[1]),
                    radius_m=loiter.radius_m,
                    step_m=step_m,
                )
            ) or self._settled(pose, loiter, step_m)
            if self.on_circle:
                log.info(
                    "tour %d: on the circle of item %d at %.1f m from its centre (d = %.1f m)",
                    self.tour_id,
                    self.seq,
                    math.hypot(pose.x_m - loiter.centre_m[0], pose.y_m - loiter.centre_m[1]),
                    self.flown_m,
                )
        node = -1 if loiter is None else loiter.node
        on = loiter is not None and self.on_circle
        lane_pose = field.Pose(
            x_m=np.array([pose.x_m]),
            y_m=np.array([pose.y_m]),
            z_m=np.array([pose.z_m]),
            heading_rad=np.array([pose.heading_rad]),
            roll_rad=np.array([pose.roll_rad]),
        )
        self.state = field.step_field(
            self.state,
            lane_pose,
            rngs=self._rngs,
            assigned_node=np.array([node], dtype=np.intp),
            on_circle=np.array([on]),
            flown_m=np.array([self.flown_m]),
        )
        if on and self.seq not in self._released and self.state.remaining_bits[0, node] <= 0.0:
            self._released.add(self.seq)
            actions.append("release")
        return actions

    def _settled(self, pose: PoseSample, loiter: Loiter, step_m: float) -> bool:
        """Circling the loiter's centre on a wider circle (two grid steps in a row)."""
        dist_m = math.hypot(pose.x_m - loiter.centre_m[0], pose.y_m - loiter.centre_m[1])
        last_m, self._last_dist_m = self._last_dist_m, dist_m
        steady = (
            last_m is not None
            and dist_m <= WIDE_CIRCLE * loiter.radius_m
            and abs(dist_m - last_m) < SETTLED_RADIAL * step_m
        )
        self._settled_steps = self._settled_steps + 1 if steady else 0
        return self._settled_steps >= 2

    def report(self) -> RadioTourReport:
        """The tour report (same fields and flags as a serve-mode tour)."""
        f = self.state
        flags = FLAG_FAILSAFE if bool(f.failsafe[0]) else 0
        if self.aborted or not self.reached_end:
            flags |= FLAG_ABORTED
        elif bool(np.all(f.remaining_bits[0] <= 0.0)):
            flags |= FLAG_COMPLETE
        nodes = node_reports(f)
        return RadioTourReport(
            tour_id=self.tour_id,
            length_m=self.flown_m,
            duration_s=self.steps * self._dt_s,
            d_max_m=self._d_max_m,
            flags=flags,
            nodes=nodes,
        )
