"""Tours: a → loiter at each waypoint → c, batched over lanes, step by step (paper §III-IV).

``fly_tours`` is ``start_tours`` followed by ``step_tours`` until every lane is done; the SITL
drives the same two functions one lane at a time, so both fly identical physics.

Stepping order of :func:`step_tours` (one Δt, every live lane at once):

1. Guidance from the state at the start of the step: on a loiter leg, toward the tangent of the
   radius-r circle about the waypoint (loiter direction from AircraftSpec), or ±ω once on the
   circle; on the leg to c, straight at c with the end-point guard (``guidance.py``).
2. Kinematics: turn by the command·Δt, fly v·Δt along the new heading; roll from the command;
   d += v·Δt.
3. Hard limit: once d > d_hardmax the tour is aborted: the leg jumps to c, ``aborted`` is set.
4. Arrival: a loiter leg latches ``on_circle`` within r + v·Δt/2 of the waypoint; on the leg to c
   the tour ends within ``acceptance_radius_m`` of c (this step still exchanges data).
5. Field (``field.step_field``) at the new pose, with the current loiter's assigned node and
   ``on_circle`` (−1 / False on the leg to c) and d for the failsafe.
6. Release: on a loiter's circle whose assigned node's data are all in, the leg advances (the
   next step already flies toward the next waypoint).

Lanes that are done stay frozen (masked); ``fly_tours`` also compacts them out now and then.
Initial heading: from a toward the first waypoint (or c when there is none).

What step 5 was given is kept as ``field_assigned_node`` / ``field_on_circle`` (step 6 may
already have moved ``leg`` on). An external-autopilot SITL reproduces the field exactly by calling
``field.step_field`` once per Δt with its own pose, the current loiter's node and its own
on-circle latch (``guidance.on_circle``); each call consumes one uniform of the lane's rng.

The generators are arguments, not state: ``start_tours`` draws the first uniform block from
``rngs`` and every ``step_tours`` takes the same ``rngs`` (``fly_tours`` compacts them with the
state).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from enum import StrEnum

import numpy as np
import numpy.typing as npt

from sitl_sim.core import field, guidance, kinematics
from sitl_sim.core.spec import World

__all__ = [
    "ServiceMode",
    "TourLanes",
    "TourPlan",
    "TourState",
    "start_tours",
    "step_tours",
    "tour_lanes",
]

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.intp]
BoolArray = npt.NDArray[np.bool_]


class ServiceMode(StrEnum):
    """Which nodes the aircraft talks to (docs/MODEL.md "Tours and autopilots")."""

    REFERENCE = "reference"
    LEARNING = "learning"


@dataclass(frozen=True, slots=True, kw_only=True)
class TourPlan:
    """One lane's tour: flown waypoints, their nodes, the service rule and the power policies."""

    waypoints_m: np.ndarray
    """(m, 2) flown waypoints in tour order [m]."""
    served_node: np.ndarray
    """(m,) int: index into ``world.nodes`` of the node each loiter serves."""
    mode: ServiceMode
    p_target_frac: np.ndarray
    """(n,) P_target per world node as a fraction of P_max, eq. (13) [-]; Reference = 1."""
    rt_db: np.ndarray
    """(n,) R_T per world node [dB]; −inf = always transmit at P_target."""
    sigma_frac: np.ndarray
    """(n,) exploration σ as a fraction of P_max [-]; 0 = deterministic."""
    phi_per_db: np.ndarray
    """(n,) sigmoid steepness φ [1/dB]."""
    d_max_m: float = math.inf
    """Soft range: beyond it every served node transmits at P_max (failsafe) [m]."""
    d_hardmax_m: float = math.inf
    """Hard range: beyond it the tour is aborted to c [m]."""


@dataclass(frozen=True, slots=True, kw_only=True)
class TourLanes:
    """Per-lane constants of the tours (waypoints padded to the longest plan)."""

    field: field.FieldLanes
    wp_x_m: FloatArray
    """(L, M) waypoint east coordinates; padded columns repeat c."""
    wp_y_m: FloatArray
    wp_node: IntArray
    """(L, M) node served by each loiter; −1 on padding."""
    n_legs: IntArray
    """(L,) number of loiters m; leg index m is the leg to c."""
    end_x_m: FloatArray
    end_y_m: FloatArray
    speed_mps: FloatArray
    omega_rps: FloatArray
    radius_m: FloatArray
    direction: FloatArray
    """(L,) +1 clockwise loiter, −1 counter-clockwise."""
    acceptance_m: FloatArray
    arrival_m: FloatArray
    """(L,) loiter arrival distance r + v·Δt/2 (``guidance.on_circle``) [m]."""
    altitude_m: FloatArray
    d_hardmax_m: FloatArray
    dt_s: float


@dataclass(frozen=True, slots=True, kw_only=True)
class TourState:
    """Everything about L tours in flight; arrays are (L,) unless noted. Never mutated."""

    lanes: TourLanes
    field: field.FieldState
    lane_index: IntArray
    """Which original lane each row is (``fly_tours`` compacts finished rows away)."""
    x_m: FloatArray
    """ENU east position [m]; the altitude is ``lanes.altitude_m``."""
    y_m: FloatArray
    """ENU north position [m]."""
    heading_rad: FloatArray
    """Course, clockwise from north [rad]."""
    roll_rad: FloatArray
    """Roll, positive right wing down [rad]."""
    turn_rate_rps: FloatArray
    """Turn rate commanded during the last step [rad/s]."""
    flown_m: FloatArray
    """Path length d flown from a [m]."""
    leg: IntArray
    """Current leg: 0..m-1 = loiter at waypoint ``leg``, m = the leg to c."""
    on_circle: BoolArray
    """The aircraft has reached the current loiter's circle (latched until release)."""
    guard: BoolArray
    """End-point guard engaged (flying straight because c is inside the turn circle)."""
    target_x_m: FloatArray
    """Current leg's target point (the waypoint, or c), east [m]."""
    target_y_m: FloatArray
    """Current leg's target point, north [m]."""
    assigned_node: IntArray
    """Node of the current loiter, −1 on the leg to c."""
    field_assigned_node: IntArray
    """Assigned node the field was given during the last step (before any release)."""
    field_on_circle: BoolArray
    """On-circle flag the field was given during the last step (before any release)."""
    done: BoolArray
    reached_end: BoolArray
    aborted: BoolArray
    steps: IntArray

    @property
    def position_m(self) -> FloatArray:
        """(L, 2) ENU position (x, y) [m]."""
        return np.stack([self.x_m, self.y_m], axis=1)

    @property
    def target_m(self) -> FloatArray:
        """(L, 2) current leg's target point [m]."""
        return np.stack([self.target_x_m, self.target_y_m], axis=1)

    @property
    def release(self) -> BoolArray:
        """The current loiter's node has all its data (the autopilot may leave the loiter)."""
        rem = self.field.remaining_bits
        idx = np.maximum(self.assigned_node, 0)
        node_done = np.take_along_axis(rem, idx[:, None], axis=1)[:, 0] <= 0.0
        return node_done & (self.assigned_node >= 0)


def tour_lanes(worlds: Sequence[World], plans: Sequence[TourPlan]) -> TourLanes:
    """The lanes' static arrays (geometry, policy, limits) for ``start_tours`` and the kernel."""
    n_lanes = len(worlds)
    n_nodes = len(worlds[0].nodes)
    if n_nodes == 0 or any(len(w.nodes) != n_nodes for w in worlds):
        raise ValueError("every world of a batch needs the same, non-zero number of nodes")
    m_max = max(len(p.served_node) for p in plans)
    end = np.array([w.end_m for w in worlds], dtype=np.float64)
    wp = np.repeat(end[:, None, :], max(m_max, 1), axis=1)
    wp_node = np.full((n_lanes, max(m_max, 1)), -1, dtype=np.intp)
    if not _pack_waypoints(plans, wp, wp_node, n_nodes):
        for i, p in enumerate(plans):
            pts = np.asarray(p.waypoints_m, dtype=np.float64).reshape(-1, 2)
            nodes = np.asarray(p.served_node, dtype=np.intp).reshape(-1)
            if len(pts) != len(nodes) or np.any((nodes < 0) | (nodes >= n_nodes)):
                raise ValueError(f"plan {i}: waypoints_m (m, 2) and served_node (m,) in [0, n)")
            wp[i, : len(pts)] = pts
            wp_node[i, : len(nodes)] = nodes
    ac = [w.aircraft for w in worlds]
    f = field.field_lanes(
        worlds,
        plans,
        learning=[p.mode == ServiceMode.LEARNING for p in plans],
        d_max_m=[p.d_max_m for p in plans],
    )
    return TourLanes(
        field=f,
        wp_x_m=wp[..., 0],
        wp_y_m=wp[..., 1],
        wp_node=wp_node,
        n_legs=np.array([len(p.served_node) for p in plans], dtype=np.intp),
        end_x_m=end[:, 0],
        end_y_m=end[:, 1],
        speed_mps=np.array([a.speed_mps for a in ac]),
        omega_rps=np.array([a.max_turn_rate_rps for a in ac]),
        radius_m=np.array([a.turn_radius_m for a in ac]),
        direction=np.array([1.0 if a.loiter_clockwise else -1.0 for a in ac]),
        acceptance_m=np.array([a.acceptance_radius_m for a in ac]),
        arrival_m=np.array([a.turn_radius_m + 0.5 * (a.speed_mps * f.dt_s) for a in ac]),
        altitude_m=np.array([a.altitude_m for a in ac]),
        d_hardmax_m=np.array([p.d_hardmax_m for p in plans], dtype=np.float64),
        dt_s=f.dt_s,
    )


def _pack_waypoints(
    plans: Sequence[TourPlan], wp: FloatArray, wp_node: IntArray, n_nodes: int
) -> bool:
    """``tour_lanes``' waypoint rows in one go when every plan has the same m ≥ 1 loiters in
    (m, 2) and (m,) arrays of valid nodes (the lab's batches); False leaves the rows to the
    per-plan loop, which also names a bad plan."""
    m = wp.shape[1]
    if any(len(p.served_node) != m for p in plans):
        return False
    try:
        pts = np.array([p.waypoints_m for p in plans], dtype=np.float64)
        nodes = np.array([p.served_node for p in plans], dtype=np.intp)
    except (TypeError, ValueError):
        return False
    if pts.shape != (len(plans), m, 2) or nodes.shape != (len(plans), m):
        return False
    if np.any((nodes < 0) | (nodes >= n_nodes)):
        return False
    wp[:] = pts
    wp_node[:] = nodes
    return True


def _targets(lanes: TourLanes, leg: IntArray) -> tuple[FloatArray, FloatArray, IntArray]:
    """Target point (x, y) and assigned node of each lane's current leg, each (L,)."""
    col = np.minimum(leg, lanes.wp_x_m.shape[1] - 1)[:, None]
    final = leg >= lanes.n_legs
    tx = np.where(final, lanes.end_x_m, np.take_along_axis(lanes.wp_x_m, col, axis=1)[:, 0])
    ty = np.where(final, lanes.end_y_m, np.take_along_axis(lanes.wp_y_m, col, axis=1)[:, 0])
    node = np.where(final, -1, np.take_along_axis(lanes.wp_node, col, axis=1)[:, 0])
    return tx, ty, node


def start_tours(
    worlds: Sequence[World], plans: Sequence[TourPlan], rngs: Sequence[np.random.Generator]
) -> TourState:
    """Pack L (world, plan, rng) lanes into the state at a, before the first step.

    Parameters
    ----------
    worlds, plans, rngs : sequences of equal length L
        One world, plan and generator per lane; all worlds have the same node count and Δt.
        Pass the same ``rngs`` to every :func:`step_tours`.

    Returns
    -------
    TourState
        Aircraft at a, heading toward the first target, all data outstanding.
    """
    if not (len(worlds) == len(plans) == len(rngs)) or not worlds:
        raise ValueError("need equally many (>= 1) worlds, plans and rngs")
    lanes = tour_lanes(worlds, plans)
    n_lanes = len(worlds)
    start = np.array([w.start_m for w in worlds], dtype=np.float64)
    leg = np.zeros(n_lanes, dtype=np.intp)
    tx, ty, node = _targets(lanes, leg)
    heading = np.arctan2(tx - start[:, 0], ty - start[:, 1])
    false = np.zeros(n_lanes, dtype=bool)
    return TourState(
        lanes=lanes,
        field=field.start_field(lanes.field, rngs=rngs),
        lane_index=np.arange(n_lanes, dtype=np.intp),
        x_m=start[:, 0],
        y_m=start[:, 1],
        heading_rad=heading,
        roll_rad=np.zeros(n_lanes),
        turn_rate_rps=np.zeros(n_lanes),
        flown_m=np.zeros(n_lanes),
        leg=leg,
        on_circle=false,
        guard=false,
        target_x_m=tx,
        target_y_m=ty,
        assigned_node=node,
        field_assigned_node=node,
        field_on_circle=false,
        done=false,
        reached_end=false,
        aborted=false,
        steps=np.zeros(n_lanes, dtype=np.intp),
    )


def _command(state: TourState) -> tuple[FloatArray, BoolArray]:
    """Step 1: turn-rate command and new guard state."""
    ln = state.lanes
    x, y, h = state.x_m, state.y_m, state.heading_rad
    tx, ty = state.target_x_m, state.target_y_m
    final = state.assigned_node < 0
    any_final = final.any()
    if any_final and final.all():
        # Everybody is on the leg to c (one lane: the end of every tour): goto only.
        return guidance.goto_turn_rate_rps(
            x, y, h, tx, ty, state.guard, radius_m=ln.radius_m, omega_rps=ln.omega_rps, dt_s=ln.dt_s
        )
    loiter = ln.direction * ln.omega_rps
    if state.on_circle.all():
        # Every lane circles its waypoint: the approach rule would be thrown away.
        turn = loiter
    else:
        approach = guidance.loiter_approach_turn_rate_rps(
            x,
            y,
            h,
            tx,
            ty,
            radius_m=ln.radius_m,
            direction=ln.direction,
            omega_rps=ln.omega_rps,
            dt_s=ln.dt_s,
        )
        turn = np.where(state.on_circle, loiter, approach) if state.on_circle.any() else approach
    if not any_final:
        return turn, state.guard
    goto, guard = guidance.goto_turn_rate_rps(
        x, y, h, tx, ty, state.guard, radius_m=ln.radius_m, omega_rps=ln.omega_rps, dt_s=ln.dt_s
    )
    return np.where(final, goto, turn), final & guard


def _fly(
    state: TourState, turn: FloatArray, live: BoolArray | None
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:
    """Step 2 (x, y, heading, turn, speed); ``live`` None = every lane flies (no masking)."""
    ln = state.lanes
    if live is None:
        x, y, h = kinematics.advance(
            state.x_m, state.y_m, state.heading_rad, turn, speed_mps=ln.speed_mps, dt_s=ln.dt_s
        )
        return x, y, h, turn, ln.speed_mps
    turn = np.where(live, turn, state.turn_rate_rps)
    # Finished lanes fly at speed 0, so they stay exactly where they are.
    speed = np.where(live, ln.speed_mps, 0.0)
    x, y, h = kinematics.advance(
        state.x_m, state.y_m, state.heading_rad, turn * live, speed_mps=speed, dt_s=ln.dt_s
    )
    return x, y, np.where(live, h, state.heading_rad), turn, speed


def step_tours(state: TourState, *, rngs: Sequence[np.random.Generator]) -> TourState:
    """Advance every live lane by one Δt, in the order of the module docstring.

    ``rngs`` are the lanes' generators, row for row (those given to :func:`start_tours`).

    When no lane is done (always, for the SITL's single lane) the ``live`` masks are skipped:
    they would select every element, so the result is the same to the bit, with fewer numpy calls.
    """
    ln = state.lanes
    live = ~state.done if state.done.any() else None
    turn, guard = _command(state)
    x, y, h, turn, speed = _fly(state, turn, live)
    roll = kinematics.roll_rad(turn)
    flown = state.flown_m + speed * ln.dt_s
    leg, on_circle, node = state.leg, state.on_circle, state.assigned_node
    tx, ty = state.target_x_m, state.target_y_m
    aborted = state.aborted
    over = flown > ln.d_hardmax_m
    abort = (
        (over & ~state.aborted if live is None else live & ~state.aborted & over)
        if over.any()
        else None
    )
    if abort is not None and abort.any():
        aborted = aborted | abort
        leg = np.where(abort, ln.n_legs, leg)
        on_circle = on_circle & ~abort
        guard = guard & ~abort
        tx, ty, node = _targets(ln, leg)
    looping = node >= 0
    dist_m = np.hypot(tx - x, ty - y)
    near_end = dist_m <= ln.acceptance_m
    arrived = (dist_m <= ln.arrival_m) & looping
    on_circle = on_circle | (arrived if live is None else arrived & live)
    reached = ~looping & near_end if live is None else live & ~looping & near_end
    pose = field.Pose(x_m=x, y_m=y, z_m=ln.altitude_m, heading_rad=h, roll_rad=roll)
    field_on_circle = on_circle & looping
    fs = field.step_field(
        state.field,
        pose,
        rngs=rngs,
        assigned_node=node,
        on_circle=field_on_circle,
        flown_m=flown,
        active=live,
    )
    field_node = node
    release = field_on_circle & (field.pick(fs.remaining_bits, np.maximum(node, 0)) <= 0.0)
    if live is not None:
        release = release & live
    if release.any():
        leg = np.where(release, leg + 1, leg)
        on_circle = on_circle & ~release
        guard = guard & ~release
        tx, ty, node = _targets(ln, leg)
    # Built directly rather than by dataclasses.replace: that costs as much as the kinematics.
    return TourState(
        lanes=ln,
        field=fs,
        lane_index=state.lane_index,
        x_m=x,
        y_m=y,
        heading_rad=h,
        roll_rad=roll,
        turn_rate_rps=turn,
        flown_m=flown,
        leg=leg,
        on_circle=on_circle,
        guard=guard,
        target_x_m=tx,
        target_y_m=ty,
        assigned_node=node,
        field_assigned_node=field_node,
        field_on_circle=field_on_circle,
        done=state.done | reached,
        reached_end=state.reached_end | reached,
        aborted=aborted,
        steps=state.steps + (1 if live is None else live),
    )
