"""Closed loop on the toy world (learning_toy.py, not the simulator): the learners save energy."""

from __future__ import annotations

import learning_toy as toy
import numpy as np
import pytest

from ferry_gcs.learning import LearnerConfig, make_agent


def _run(algorithm: str, seed: int, n_trials: int = 100) -> tuple[np.ndarray, np.ndarray]:
    prob = toy.problem()
    agent = make_agent(algorithm, LearnerConfig(), seed=seed)
    env = np.random.default_rng(1000 + seed)
    agent.start_run(prob)
    energy, length = [], []
    for t in range(n_trials):
        rep = toy.fly(agent.propose(), prob.d_max_m, t, rng=env)
        agent.observe(rep)
        energy.append(rep.nodes[0].energy_j)
        length.append(rep.length_m)
    return np.array(energy), np.array(length)


def test_toy_reference_is_what_the_toy_says() -> None:
    ref = toy.reference_tour()
    # Full power from the first step; the pass is 40 m plus 2 m per metre of waypoint error
    # (|(1.5, −1)| = 1.803 m), and the data are in before the pass ends.
    assert ref.length_m == 40.0 + 2.0 * np.hypot(1.5, -1.0)
    assert ref.nodes[0].delivered_bits == 20.0


def test_pgrl_reduces_energy_against_reference_within_100_trials() -> None:
    ref = toy.reference_tour()
    d_max_m = toy.problem().d_max_m
    last = []
    for seed in range(3):
        energy, length = _run("pgrl", seed)
        ratio_late = energy[-20:].mean() / ref.nodes[0].energy_j
        last.append(ratio_late)
        assert ratio_late < 0.75, (seed, ratio_late)
        assert energy[-20:].mean() < energy[:20].mean()
        assert np.median(length[-20:]) < d_max_m  # it does not live past the cliff
    assert np.mean(last) < 0.6


def test_transfer_metapolicy_saves_energy_sooner_than_pgrl() -> None:
    # Eq. (22)'s Θ lowers P_target and raises R_T while d/d_max < 0.95, every trial, so its first
    # 20 trials should already beat PGRL's (which steps only every 4th trial).
    pgrl = np.mean([_run("pgrl", s, 20)[0].mean() for s in range(3)])
    transfer = np.mean([_run("transfer", s, 20)[0].mean() for s in range(3)])
    assert transfer < 0.9 * pgrl


def _run_means(
    algorithm: str, seed: int, n_runs: int, n_trials: int, config: LearnerConfig | None = None
) -> np.ndarray:
    """Mean energy per run / Reference over one experiment (the metapolicy carries over)."""
    prob = toy.problem()
    agent = make_agent(algorithm, LearnerConfig(), seed=seed)
    env = np.random.default_rng(50 + seed)
    means = []
    for _ in range(n_runs):
        agent.start_run(prob)
        energy = []
        for t in range(n_trials):
            rep = toy.fly(agent.propose(), prob.d_max_m, t, rng=env)
            agent.observe(rep)
            energy.append(rep.nodes[0].energy_j)
        agent.end_run()
        means.append(np.mean(energy) / prob.reference_energy_j)
    return np.array(means)


@pytest.mark.parametrize("rule", ["natural", "plain"])
def test_metapolicy_improves_across_runs(rule: str) -> None:
    # Run 1 of PGRL+μ steers with Θ = 0: random-direction power steps (≈ 0.8 of Reference on the
    # toy). G(PO)MDP after each run learns to lower power; by runs 4-6 it beats its first run and
    # plain PGRL on the same problems, with either step rule for Θ (plain: measured ≈ 0.47 vs
    # ≈ 0.7 for seeds 0-3).
    meta = _run_means("pgrl-mu", 0, 6, 60, LearnerConfig(meta_step_rule=rule))
    pgrl = _run_means("pgrl", 0, 6, 60)
    assert meta[3:].mean() < 0.75 * meta[0]
    assert meta[3:].mean() < pgrl[3:].mean()
