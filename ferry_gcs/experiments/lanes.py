"""The lab's per-lane translation: a preset problem ↔ the learner's view, proposals ↔ tour plans.

The general translation (any mission against any world, by node id) is ``bridge.py``; the lab only
flies preset problems, whose mission node order IS the world node order (ids n1..nk in world
order), so here the mapping is the identity and the hot loop (millions of tours) skips the id
lookups. ``tests/experiments`` checks these against ``bridge.py`` where it offers the same.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

from ferry_gcs.config.schema import nearest_neighbour_order
from ferry_gcs.learning import NodeReport, ProblemInfo, Proposal, TourReport
from sitl_sim.core import ServiceMode, TourBatch, TourPlan
from sitl_sim.core.problems import Problem

IntArray = npt.NDArray[np.intp]

__all__ = [
    "plan_from_proposal",
    "problem_info",
    "reference_plan",
    "reports",
    "served_order",
    "tour_order",
]


def tour_order(problem: Problem) -> tuple[int, ...]:
    """Visiting order of a preset problem: as given, or nearest-neighbour over assumed positions."""
    if problem.order == "nearest":
        return nearest_neighbour_order(problem.world.start_m, list(problem.assumed_positions_m))
    return tuple(range(len(problem.world.nodes)))


def problem_info(problem: Problem, *, d_max_m: float, reference_energy_j: float) -> ProblemInfo:
    """What the learner is told: ids, order, the assumed positions as initial θ_w, d_max, E_ref."""
    return ProblemInfo.at_assumed_positions(
        node_ids=tuple(n.id for n in problem.world.nodes),
        tour_order=tour_order(problem),
        assumed_positions_m=np.array(problem.assumed_positions_m, dtype=np.float64),
        d_max_m=d_max_m,
        reference_energy_j=reference_energy_j,
    )


def reference_plan(problem: Problem) -> TourPlan:
    """The Reference tour: waypoints at the assumed positions, full power to the target node."""
    order = tour_order(problem)
    n = len(problem.world.nodes)
    return TourPlan(
        waypoints_m=np.array(problem.assumed_positions_m, dtype=np.float64)[list(order)],
        served_node=np.array(order, dtype=np.intp), mode=ServiceMode.REFERENCE,
        p_target_frac=np.ones(n), rt_db=np.full(n, -math.inf), sigma_frac=np.zeros(n),
        phi_per_db=np.ones(n))  # fmt: skip


def plan_from_proposal(
    proposal: Proposal, order: Sequence[int] | IntArray, *, d_max_m: float
) -> TourPlan:
    """The tour a proposal asks for (power parameters in mission = world node order).

    ``order`` may be a (read-only) intp array, which the plan then shares (`served_order`): the
    lab flies a run's order on every trial."""
    power = proposal.power
    policy = np.array(
        [
            [p.p_target_frac for p in power],
            [p.rt_db for p in power],
            [p.sigma_frac for p in power],
            [p.phi_per_db for p in power],
        ],
        dtype=np.float64,
    ).reshape(4, len(power))
    return TourPlan(
        waypoints_m=np.array(proposal.waypoints_m, dtype=np.float64),
        served_node=np.asarray(order, dtype=np.intp),
        mode=ServiceMode.LEARNING if proposal.learning_autopilot else ServiceMode.REFERENCE,
        p_target_frac=policy[0], rt_db=policy[1], sigma_frac=policy[2], phi_per_db=policy[3],
        d_max_m=d_max_m)  # fmt: skip


def served_order(order: Sequence[int]) -> IntArray:
    """A tour order as the read-only array plans can share (`plan_from_proposal`)."""
    out = np.array(order, dtype=np.intp)
    out.flags.writeable = False
    return out


def reports(
    batch: TourBatch, req_bits: Sequence[Sequence[float]], tour_ids: Sequence[int]
) -> list[TourReport]:
    """One TourReport per lane of a flown batch (nodes in world = mission order)."""
    out = []
    energy, bits, elig = (batch.energy_j.tolist(), batch.delivered_bits.tolist(),
                          batch.eligibility.tolist())  # fmt: skip
    length, duration = batch.length_m.tolist(), batch.duration_s.tolist()
    failsafe, aborted = batch.failsafe.tolist(), batch.aborted.tolist()
    for i, tid in enumerate(tour_ids):
        nodes = tuple(
            NodeReport(energy_j=energy[i][j], delivered_bits=bits[i][j], req_bits=req,
                       eligibility=(elig[i][j][0], elig[i][j][1]))
            for j, req in enumerate(req_bits[i]))  # fmt: skip
        out.append(
            TourReport(
                tour_id=int(tid),
                length_m=length[i],
                duration_s=duration[i],
                nodes=nodes,
                failsafe=bool(failsafe[i]),
                aborted=bool(aborted[i]),
            )
        )
    return out
