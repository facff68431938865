"""The lab's translation layer between a mission (what the GCS knows) and a world (the truth).

Only ``ferry_gcs.experiments`` may import ``sitl_sim``; this module is where the two meet.
Conventions: a ``Proposal`` lists waypoints in TOUR order and power policies in MISSION node
order; a ``TourPlan`` and a ``TourOutcome`` index nodes by WORLD node order. The two node orders
are matched by id (``world_index``). Waypoints are clamped into the mission's geofence.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ferry_gcs.config import MissionSpec, check_nodes_in_world, load_mission
from ferry_gcs.config.problem import half_power_proposal, reference_proposal
from ferry_gcs.errors import ConfigError, FerryError
from ferry_gcs.learning.trial import NodeReport, Proposal, TourReport
from sitl_sim import SimInputError
from sitl_sim.core.batch import TourOutcome, fly_tours
from sitl_sim.core.spec import World
from sitl_sim.core.tour import ServiceMode, TourPlan
from sitl_sim.worldfile import LoadedWorld, load_world

__all__ = [
    "d_max_for",
    "fly_plan",
    "half_power_proposal",
    "load_pair",
    "load_world_file",
    "plan_from_proposal",
    "reference_length_m",
    "reference_plan",
    "reference_proposal",
    "report_from_outcome",
    "world_index",
]

REFERENCE_SEED = 0
"""Seed of the rng handed to a Reference tour flown to measure d_max (it draws nothing)."""


def load_world_file(path: str | Path) -> LoadedWorld:
    """``sitl_sim.worldfile.load_world`` with its one-line error re-raised as ``ConfigError``."""
    try:
        return load_world(path)
    except SimInputError as exc:
        raise ConfigError(str(exc)) from None


def load_pair(world_path: str | Path, mission_path: str | Path) -> tuple[LoadedWorld, MissionSpec]:
    """Load a world and a mission and check that every mission node id is in the world."""
    loaded = load_world_file(world_path)
    mission = load_mission(mission_path)
    check_nodes_in_world(mission, [n.id for n in loaded.world.nodes], mission_file=mission_path)
    return loaded, mission


def world_index(mission: MissionSpec, world: World) -> np.ndarray:
    """(n_mission,) int: the world node index of each mission node, matched by id."""
    by_id = {node.id: k for k, node in enumerate(world.nodes)}
    missing = [i for i in mission.node_ids if i not in by_id]
    if missing:
        raise ConfigError(f"mission {mission.name!r}: node ids not in world: {', '.join(missing)}")
    return np.array([by_id[i] for i in mission.node_ids], dtype=np.intp)


def plan_from_proposal(
    mission: MissionSpec, world: World, proposal: Proposal, *, d_max_m: float
) -> TourPlan:
    """The simulator's ``TourPlan`` for one proposal.

    World nodes the mission does not list keep Reference settings (full power, no threshold)
    and get no loiter. ``d_hardmax_m`` comes from the mission (None = no hard limit).
    """
    index = world_index(mission, world)
    order = np.asarray(mission.tour_order, dtype=np.intp)
    waypoints_m = np.asarray(proposal.waypoints_m, dtype=np.float64).reshape(-1, 2)
    if len(waypoints_m) != len(order) or len(proposal.power) != len(index):
        raise ValueError(
            f"proposal has {len(waypoints_m)} waypoints and {len(proposal.power)} power policies;"
            f" the mission has {len(index)} nodes"
        )
    if mission.geofence is not None:
        waypoints_m = mission.geofence.clamp(waypoints_m)
    n = len(world.nodes)
    p_target, rt_db = np.ones(n), np.full(n, -math.inf)
    sigma, phi = np.zeros(n), np.ones(n)
    for j, params in zip(index, proposal.power, strict=True):
        p_target[j], rt_db[j] = params.p_target_frac, params.rt_db
        sigma[j], phi[j] = params.sigma_frac, params.phi_per_db
    hard_m = math.inf if mission.d_hardmax_m is None else mission.d_hardmax_m
    mode = ServiceMode.LEARNING if proposal.learning_autopilot else ServiceMode.REFERENCE
    return TourPlan(
        waypoints_m=waypoints_m, served_node=index[order], mode=mode, p_target_frac=p_target,
        rt_db=rt_db, sigma_frac=sigma, phi_per_db=phi, d_max_m=d_max_m, d_hardmax_m=hard_m,
    )  # fmt: skip


def reference_plan(mission: MissionSpec, world: World, *, d_max_m: float = math.inf) -> TourPlan:
    """The Reference tour's plan (no failsafe unless ``d_max_m`` is given)."""
    return plan_from_proposal(mission, world, reference_proposal(mission), d_max_m=d_max_m)


def fly_plan(world: World, plan: TourPlan, *, rng: np.random.Generator) -> TourOutcome:
    """Fly one tour (``sitl_sim.core.fly_tours`` with one lane)."""
    return fly_tours([world], [plan], [rng]).lane(0)


def reference_length_m(mission: MissionSpec, world: World) -> float:
    """Length d of one Reference tour [m] (deterministic: Reference draws no exploration).

    Raises ``FerryError`` if the tour does not reach the end point (step cap or d_hardmax).
    """
    plan = reference_plan(mission, world)
    out = fly_plan(world, plan, rng=np.random.default_rng(REFERENCE_SEED))
    if out.aborted or not out.reached_end:
        raise FerryError(
            f"mission {mission.name!r}: the Reference tour did not reach the end point "
            f"(flew {out.length_m:.1f} m); cannot measure d_max"
        )
    return out.length_m


def d_max_for(mission: MissionSpec, world: World) -> float:
    """d_max [m]: the mission's ``d_max_m``, else ``reference_factor`` × a Reference tour."""
    if mission.d_max_m is not None:
        return mission.d_max_m
    assert mission.reference_factor is not None  # the loader demands one of the two
    return mission.reference_factor * reference_length_m(mission, world)


def report_from_outcome(
    outcome: TourOutcome, mission: MissionSpec, tour_id: int, *, world: World
) -> TourReport:
    """The ``TourReport`` the learner sees: per-node numbers in MISSION node order.

    ``world`` maps mission nodes to the outcome's world-ordered arrays (and gives req_bits).
    """
    nodes = tuple(
        NodeReport(
            energy_j=float(outcome.energy_j[j]),
            delivered_bits=float(outcome.delivered_bits[j]),
            req_bits=world.nodes[j].req_bits,
            eligibility=(float(outcome.eligibility[j, 0]), float(outcome.eligibility[j, 1])),
        )
        for j in world_index(mission, world)
    )
    return TourReport(
        tour_id=tour_id, length_m=outcome.length_m, duration_s=outcome.duration_s, nodes=nodes,
        failsafe=outcome.failsafe, aborted=outcome.aborted,
    )  # fmt: skip
