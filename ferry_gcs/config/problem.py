"""What a mission tells a learner and the fixed tours flown from it (one copy for the daemon and
the lab): the Reference and Half-power proposals at the assumed node positions, and the
``ProblemInfo`` an agent starts a run with."""

from __future__ import annotations

import math

import numpy as np

from ferry_gcs.config.schema import MissionSpec
from ferry_gcs.learning.records import ProblemInfo
from ferry_gcs.learning.trial import PowerParams, Proposal

__all__ = ["half_power_proposal", "problem_info", "reference_proposal"]


def _fixed_power_proposal(
    mission: MissionSpec, p_frac: float, *, learning_autopilot: bool
) -> Proposal:
    # Waypoints at the assumed positions (tour order), every node at p_frac, no threshold.
    waypoints = tuple(mission.nodes[i].assumed_position_m for i in mission.tour_order)
    power = PowerParams(p_target_frac=p_frac, rt_db=-math.inf, sigma_frac=0.0, phi_per_db=1.0)
    return Proposal(
        waypoints_m=waypoints,
        power=(power,) * len(mission.nodes),
        learning_autopilot=learning_autopilot,
    )


def reference_proposal(mission: MissionSpec) -> Proposal:
    """The Reference tour: waypoints at the assumed positions, full power, target node only."""
    return _fixed_power_proposal(mission, 1.0, learning_autopilot=False)


def half_power_proposal(mission: MissionSpec) -> Proposal:
    """Half-power at the assumed positions: learning autopilot, power fixed at half_power_frac."""
    return _fixed_power_proposal(mission, mission.learner.half_power_frac, learning_autopilot=True)


def problem_info(mission: MissionSpec, *, d_max_m: float, reference_energy_j: float) -> ProblemInfo:
    """What the agent is told about the mission."""
    assumed = np.array([n.assumed_position_m for n in mission.nodes], dtype=np.float64)
    return ProblemInfo.at_assumed_positions(
        node_ids=mission.node_ids,
        tour_order=mission.tour_order,
        assumed_positions_m=assumed,
        d_max_m=d_max_m,
        reference_energy_j=reference_energy_j,
        node_weights=tuple(mission.node_weights),
    )
