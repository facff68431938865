"""The lab's side of "the daemon learns what the lab learns": the first epoch flown in-process."""

from __future__ import annotations

import numpy as np

from ferry_gcs.config import MissionSpec
from ferry_gcs.config.problem import problem_info
from ferry_gcs.experiments.bridge import (
    fly_plan,
    plan_from_proposal,
    reference_plan,
    report_from_outcome,
)
from ferry_gcs.learning import TrialUpdate, make_agent
from sitl_sim.core.spec import World


def lab_first_epoch(mission: MissionSpec, world: World, seed: int) -> tuple[float, TrialUpdate]:
    """d_max and the update after tour 3 (the first PGRL epoch) of a pgrl agent flown in-process,
    with the daemon's seeds: the Reference tour on rng 0, tour t on rng [seed, t]."""
    ref = fly_plan(world, reference_plan(mission, world), rng=np.random.default_rng(0))
    d_max_m = mission.reference_factor * ref.length_m
    agent = make_agent("pgrl", mission.learner, seed=seed)
    agent.start_run(
        problem_info(mission, d_max_m=d_max_m, reference_energy_j=float(np.sum(ref.energy_j)))
    )
    for tour_id in range(4):
        plan = plan_from_proposal(mission, world, agent.propose(), d_max_m=d_max_m)
        out = fly_plan(world, plan, rng=np.random.default_rng([seed, tour_id]))
        update = agent.observe(report_from_outcome(out, mission, tour_id, world=world))
    return d_max_m, update


def assert_same_first_epoch(logged: TrialUpdate, update: TrialUpdate) -> None:
    """The daemon's logged update of tour 3 vs the lab's: the same epoch step, within the degE7
    waypoints (1e-7 deg ≈ 1.1 cm) and REAL32 params that went over the wire: θ_w to 1 cm of a
    0.5 m step (α_w), θ_p to 1e-3 of a 0.3 step (α_e)."""
    assert update.epoch_step and logged.epoch_step
    np.testing.assert_allclose(logged.theta_power_after, update.theta_power_after, atol=1e-3)
    np.testing.assert_allclose(
        logged.theta_waypoints_after_m, update.theta_waypoints_after_m, atol=0.01
    )
