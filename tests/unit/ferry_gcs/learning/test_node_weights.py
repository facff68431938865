"""Eq. (7)'s φ_j: the mission's node weights reach the agent's reward."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from ferry_gcs.learning import LearnerConfig, ProblemInfo, make_agent
from ferry_gcs.learning.agent import Agent
from ferry_gcs.learning.trial import NodeReport, TourReport


def _problem(weights: tuple[float, ...] | None) -> ProblemInfo:
    return ProblemInfo(
        node_ids=("a", "b"),
        tour_order=(0, 1),
        initial_waypoints_m=np.array([[0.0, 0.0], [10.0, 0.0]]),
        d_max_m=100.0,
        reference_energy_j=1000.0,
        node_weights=weights,
    )


def _report() -> TourReport:
    nodes = (
        NodeReport(energy_j=300.0, delivered_bits=20.0, req_bits=20.0, eligibility=(0.1, 0.2)),
        NodeReport(energy_j=500.0, delivered_bits=20.0, req_bits=20.0, eligibility=(0.3, 0.4)),
    )
    # d = 102 m over d_max = 100 m: overrun term 2^3 = 8.
    return TourReport(tour_id=0, length_m=102.0, duration_s=102.0, nodes=nodes, failsafe=True)


@pytest.mark.parametrize(
    ("weights", "expected"),
    [
        (None, -(8.0 + 300.0 + 500.0)),  # φ = 1 for every node
        ((2.0, 0.5), -(8.0 + 2.0 * 300.0 + 0.5 * 500.0)),
    ],
)
def test_reward_uses_the_node_weights(weights: tuple[float, ...] | None, expected: float) -> None:
    agent = make_agent("pgrl", LearnerConfig(), seed=3)
    agent.start_run(_problem(weights))
    agent.propose()
    update = agent.observe(_report())
    assert update.reward == pytest.approx(expected, rel=1e-12)


def test_weights_survive_the_state_round_trip() -> None:
    agent = make_agent("pgrl", LearnerConfig(), seed=3)
    agent.start_run(_problem((2.0, 0.5)))
    clone = Agent.from_state(json.loads(json.dumps(agent.state())))
    clone.propose()
    assert clone.observe(_report()).reward == pytest.approx(-(8.0 + 600.0 + 250.0), rel=1e-12)


def test_one_weight_per_node_is_required() -> None:
    with pytest.raises(ValueError, match="node_weights"):
        _problem((1.0,))
    with pytest.raises(ValueError, match="node_weights"):
        dataclasses.replace(_problem(None), node_weights=(1.0, -1.0))
