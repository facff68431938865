"""`Agent.discard()`: a tour cut short at d_hardmax is dropped unlearned and a fresh one drawn."""

from __future__ import annotations

import json

import learning_toy as toy
import numpy as np
import pytest

from ferry_gcs.learning import LearnerConfig, make_agent
from ferry_gcs.learning.agent import Agent
from ferry_gcs.learning.trial import NodeReport, TourReport


def _aborted(tour_id: int) -> TourReport:
    # Huge eligibilities and a tiny energy: if any of it were learned, θ_p would jump.
    node = NodeReport(energy_j=1.0, delivered_bits=0.0, req_bits=20.0, eligibility=(1e3, -1e3))
    return TourReport(
        tour_id=tour_id,
        length_m=500.0,
        duration_s=500.0,
        nodes=(node,),
        failsafe=False,
        aborted=True,
    )


def _agent(seed: int = 3) -> Agent:
    agent = make_agent("pgrl-mu", LearnerConfig(), seed=seed)
    agent.start_run(toy.problem())
    return agent


def _fly(agent: Agent, tour_id: int, env: np.random.Generator) -> object:
    return agent.observe(toy.fly(agent.propose(), toy.problem().d_max_m, tour_id, rng=env))


def test_discard_learns_nothing_and_draws_a_fresh_tour() -> None:
    agent = _agent()
    env = np.random.default_rng(0)
    for t in range(3):
        _fly(agent, t, env)
    run_before = {k: v for k, v in agent.state()["run"].items() if k != "pending"}
    first = agent.propose()
    upd = agent.observe(_aborted(3))
    assert upd.aborted and upd.reward is None and upd.trial == 4
    agent.discard()
    run_after = agent.state()["run"]
    assert run_after["pending"] is None
    # No reward, no eligibility, no epoch entry, the trial counter unchanged.
    assert {k: v for k, v in run_after.items() if k != "pending"} == run_before
    assert len(run_after["epoch_r"]) == 3 and run_after["trial"] == 3
    second = agent.propose()
    assert second.waypoints_m != first.waypoints_m  # a new exploration draw (σ_w > 0)
    assert second.power == first.power  # θ_p did not move
    # The next non-aborted trial is the epoch's 4th: the PGRL step comes exactly there.
    ok = agent.observe(toy.fly(second, toy.problem().d_max_m, 4, rng=env))
    assert ok.trial == 4 and ok.epoch_step


def test_discard_equals_skipping_one_exploration_draw() -> None:
    # The discarded proposal consumes exactly its draw: an agent that proposes, discards and
    # proposes again makes the same second draw as one whose rng drew one tour and threw it away.
    a, b = _agent(7), _agent(7)
    a.propose()
    a.discard()
    b.propose()
    state = b.state()
    state["run"]["pending"] = None
    b = Agent.from_state(json.loads(json.dumps(state)))
    assert a.propose() == b.propose()
    assert a.state() == b.state()


def test_state_round_trip_after_discard_continues_bit_for_bit() -> None:
    a = _agent(11)
    env = np.random.default_rng(1)
    for t in range(5):
        _fly(a, t, env)
    a.propose()
    a.observe(_aborted(5))
    a.discard()
    snap = json.dumps(a.state(), allow_nan=False)
    b = Agent.from_state(json.loads(snap))
    assert b.state() == json.loads(snap)
    ra = [_fly(a, 6 + t, np.random.default_rng(t)) for t in range(6)]
    rb = [_fly(b, 6 + t, np.random.default_rng(t)) for t in range(6)]
    assert ra == rb
    assert a.end_run() == b.end_run()


def test_discard_needs_a_pending_proposal() -> None:
    agent = _agent()
    with pytest.raises(ValueError, match="discard"):
        agent.discard()
    _fly(agent, 0, np.random.default_rng(0))
    with pytest.raises(ValueError, match="discard"):
        agent.discard()
