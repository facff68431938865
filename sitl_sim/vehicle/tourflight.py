"""A ferry tour flown by the core's step API (``start_tours`` / ``step_tours``), one lane.

The mission (home, a, one NAV_LOITER_UNLIM per served node, c) is decoded from its degE7 through
the origin, the radio and node params become the ``TourPlan``, and the rng is
``default_rng([seed, tour_id])``: so the tour equals ``sitl_sim.core.fly_tours`` on the same plan.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from sitl_sim.core.spec import World
from sitl_sim.core.tour import ServiceMode, TourPlan, TourState, start_tours, step_tours
from sitl_sim.vehicle.geo import Origin
from sitl_sim.vehicle.mission_items import CMD, MissionItem
from sitl_sim.vehicle.navigator import Pose
from sitl_sim.vehicle.outgoing import Outgoing
from sitl_sim.vehicle.radio import (
    FLAG_ABORTED,
    FLAG_COMPLETE,
    FLAG_FAILSAFE,
    FerryRadio,
    RadioTourReport,
    node_reports,
)

__all__ = ["CoreTour", "is_tour_mission", "tour_inputs"]


def is_tour_mission(items: tuple[MissionItem, ...]) -> bool:
    """Home, NAV_WAYPOINT a, ≥ 1 NAV_LOITER_UNLIM, NAV_WAYPOINT c, and nothing else."""
    return (
        len(items) >= 4
        and items[1].command == CMD.NAV_WAYPOINT
        and items[-1].command == CMD.NAV_WAYPOINT
        and all(it.command == CMD.NAV_LOITER_UNLIM for it in items[2:-1])
    )


def tour_inputs(
    world: World, origin: Origin, items: tuple[MissionItem, ...], radio: FerryRadio
) -> tuple[World, TourPlan]:
    """The world (a, c, requirements, loiter direction from the mission) and plan of a tour."""
    loiters = items[2:-1]
    a_m = origin.from_e7(items[1].x, items[1].y)
    c_m = origin.from_e7(items[-1].x, items[-1].y)
    nodes = tuple(
        dataclasses.replace(n, req_bits=r)
        for n, r in zip(world.nodes, radio.req_bits(), strict=True)
    )
    clockwise = loiters[0].param3 >= 0.0
    aircraft = dataclasses.replace(world.aircraft, loiter_clockwise=clockwise)
    world = dataclasses.replace(world, start_m=a_m, end_m=c_m, nodes=nodes, aircraft=aircraft)
    learning = radio.params["OPPORTUNISTIC"] == 1.0
    node_p = [p.values() for p in radio.nodes]
    n = len(node_p)
    plan = TourPlan(
        waypoints_m=np.array([origin.from_e7(it.x, it.y) for it in loiters], dtype=np.float64),
        served_node=np.array(radio.serve_order(len(loiters)), dtype=np.intp),
        mode=ServiceMode.LEARNING if learning else ServiceMode.REFERENCE,
        # Reference service: full power, always on, no draws (docs/MODEL.md "Tours and autopilots").
        p_target_frac=np.array([v["P_TARGET"] for v in node_p]) if learning else np.ones(n),
        rt_db=np.array([v["RT_DB"] for v in node_p]) if learning else np.full(n, -math.inf),
        sigma_frac=np.array([v["SIGMA"] for v in node_p]) if learning else np.zeros(n),
        phi_per_db=np.array([v["PHI"] for v in node_p]),
        d_max_m=radio.limit_m("D_MAX_M"),
        d_hardmax_m=radio.limit_m("D_HARDMAX_M"),
    )
    return world, plan


class CoreTour:
    """One tour in flight: the autopilot steps it and reads the pose and the current item."""

    def __init__(
        self,
        world: World,
        plan: TourPlan,
        *,
        seed: int,
        tour_id: int,
        radio: FerryRadio,
        last_seq: int,
    ) -> None:
        self._rngs = (np.random.default_rng([seed, tour_id]),)
        self._state: TourState = start_tours([world], [plan], self._rngs)
        self._radio = radio
        self._tour_id = tour_id
        self._d_max_m = plan.d_max_m
        self._last_seq = last_seq
        self._dt_s = world.aircraft.dt_s
        self.pose = self._pose()
        self.seq = 2

    def _pose(self) -> Pose:
        s = self._state
        return Pose(
            x_m=float(s.position_m[0, 0]),
            y_m=float(s.position_m[0, 1]),
            heading_rad=float(s.heading_rad[0]),
            turn_rate_rps=float(s.turn_rate_rps[0]),
            speed_mps=float(s.lanes.speed_mps[0]),
        )

    @property
    def state(self) -> TourState:
        """The core state (tests compare it with ``fly_tours``)."""
        return self._state

    def step(self) -> tuple[list[int], bool]:
        """One Δt of ``step_tours``; loiters released this step and the end are reported."""
        before = int(self._state.leg[0])
        self._state = step_tours(self._state, rngs=self._rngs)
        self.pose = self._pose()
        after = int(self._state.leg[0])
        reached = list(range(2 + before, 2 + after))
        self.seq = 2 + after
        finished = bool(self._state.done[0])
        if finished:
            reached.append(self._last_seq)
        return reached, finished

    def report(self, *, aborted: bool) -> RadioTourReport:
        """The tour report from the core state."""
        s = self._state
        f = s.field
        flags = FLAG_FAILSAFE if bool(f.failsafe[0]) else 0
        if aborted or bool(s.aborted[0]):
            flags |= FLAG_ABORTED
        elif bool(s.reached_end[0]) and bool(np.all(f.remaining_bits[0] <= 0.0)):
            flags |= FLAG_COMPLETE
        nodes = node_reports(f)
        return RadioTourReport(
            tour_id=self._tour_id,
            length_m=float(s.flown_m[0]),
            duration_s=float(s.steps[0]) * self._dt_s,
            d_max_m=self._d_max_m,
            flags=flags,
            nodes=nodes,
        )

    def close(self, *, aborted: bool) -> list[Outgoing]:
        """Hand the report to the radio (which sends it until acknowledged)."""
        return self._radio.finish(self.report(aborted=aborted))
