"""The Agent protocol: determinism, exact JSON round-trip, aborted trials, projection, epochs."""

from __future__ import annotations

import dataclasses
import json
import math

import learning_toy as toy
import numpy as np
import pytest

from ferry_gcs.learning import LearnerConfig, ProblemInfo, make_agent
from ferry_gcs.learning.agent import Agent
from ferry_gcs.learning.exploit import truncated_normal_mean
from ferry_gcs.learning.trial import NodeReport, TourReport

ALGORITHMS = ["reference", "half-power", "pgrl", "pgrl-mu", "autodetect", "transfer"]


def _report(
    tour_id: int,
    energies: list[float],
    length_m: float,
    elig: list[tuple[float, float]] | None = None,
    aborted: bool = False,
) -> TourReport:
    elig = elig or [(0.0, 0.0)] * len(energies)
    nodes = tuple(
        NodeReport(energy_j=e, delivered_bits=20.0, req_bits=20.0, eligibility=g)
        for e, g in zip(energies, elig, strict=True)
    )
    return TourReport(
        tour_id=tour_id,
        length_m=length_m,
        duration_s=length_m,
        nodes=nodes,
        failsafe=False,
        aborted=aborted,
    )


def _three_nodes() -> ProblemInfo:
    return ProblemInfo(
        node_ids=("a", "b", "c"),
        tour_order=(2, 0, 1),
        initial_waypoints_m=np.array([[30.0, 5.0], [10.0, 10.0], [20.0, 30.0]]),
        d_max_m=200.0,
        reference_energy_j=30000.0,
    )


def _drive(
    agent: Agent, problem: ProblemInfo, env: np.random.Generator, n: int, start_id: int = 0
) -> list:
    out = []
    for t in range(n):
        prop = agent.propose()
        out.append((prop, agent.observe(toy.fly(prop, problem.d_max_m, start_id + t, rng=env))))
    return out


@pytest.mark.parametrize("algorithm", ALGORITHMS)
def test_state_json_round_trip_continues_bit_for_bit(algorithm: str) -> None:
    prob = toy.problem()
    a = make_agent(algorithm, LearnerConfig(), seed=11)
    a.start_run(prob)
    _drive(a, prob, np.random.default_rng(1), 10)
    a.end_run()
    a.start_run(prob)
    _drive(a, prob, np.random.default_rng(2), 6)
    a.propose()  # a pending proposal must survive the snapshot
    snap = json.dumps(a.state(), allow_nan=False)  # strict JSON: no NaN/Infinity in the state
    b = Agent.from_state(json.loads(snap))
    assert b.state() == json.loads(snap)
    ra = _drive(a, prob, np.random.default_rng(3), 9, 100)
    rb = _drive(b, prob, np.random.default_rng(3), 9, 100)
    assert ra == rb
    assert a.end_run() == b.end_run()
    a.start_run(prob)
    b.start_run(prob)
    cont_a = _drive(a, prob, np.random.default_rng(4), 5)
    assert cont_a == _drive(b, prob, np.random.default_rng(4), 5)
    assert np.array_equal(a.theta_meta, b.theta_meta)


def test_same_seed_same_proposals_other_seed_differs() -> None:
    prob = toy.problem()
    runs = []
    for seed in (5, 5, 6):
        agent = make_agent("autodetect", LearnerConfig(), seed=seed)
        agent.start_run(prob)
        runs.append([p for p, _ in _drive(agent, prob, np.random.default_rng(0), 12)])
    assert runs[0] == runs[1]
    assert runs[0] != runs[2]
    ss = make_agent("pgrl", LearnerConfig(), seed=np.random.SeedSequence(5))
    ss.start_run(prob)
    assert ss.propose() == runs[0][0]  # an int seed and its SeedSequence agree


def test_aborted_report_is_not_learned_and_is_retried() -> None:
    prob = toy.problem()
    agent = make_agent("pgrl-mu", LearnerConfig(), seed=3)
    agent.start_run(prob)
    _drive(agent, prob, np.random.default_rng(0), 3)
    prop = agent.propose()
    before = agent.state()
    upd = agent.observe(_report(99, [1.0], 5.0, [(1e3, -1e3)], aborted=True))
    assert upd.aborted and upd.reward is None and not upd.epoch_step and upd.trial == 4
    assert agent.state() == before
    assert agent.propose() == prop  # the retry flies the same tour, no new draw
    ok = agent.observe(toy.fly(prop, prob.d_max_m, 100, rng=np.random.default_rng(9)))
    assert ok.trial == 4 and ok.epoch_step


def test_epoch_step_matches_hand_computed_eq5_eq6() -> None:
    # PGRL, one node. Energies [60, 30, 20, 10] inside d_max: r = −E. e_P = [1, −1, 2, 0]:
    #   μ = 0.5, b = Σe²r/Σe² = (−60 − 30 − 80 + 0)/6 = −28.33,
    #   g_P = ¼[0.5(−31.67) − 1.5(−1.67) + 1.5(8.33) − 0.5(18.33)] = −2.5.
    # e_R = 0.5 in every trial: g_R = 0. Eq. (6): θ_p = [1, −30] + 0.3·(−1, 0) = [0.7, −30]
    # (the paper's constant α_e: w = 0; the cliff rule has its own test below).
    prob = toy.problem()
    agent = make_agent("pgrl", LearnerConfig(power_cliff_width=0.0, rt_init_db=-30.0), seed=0)
    agent.start_run(prob)
    for t, (e, ep) in enumerate(zip([60.0, 30.0, 20.0, 10.0], [1.0, -1.0, 2.0, 0.0], strict=True)):
        agent.propose()
        upd = agent.observe(_report(t, [e], 50.0, [(ep, 0.5)]))
        assert upd.epoch_step == (t == 3) and upd.meta_step is None
    np.testing.assert_allclose(agent.theta_power, [[0.7, -30.0]], rtol=1e-12)
    np.testing.assert_allclose(upd.pgrl_power_step, [[-0.3, 0.0]], atol=1e-12)
    # The waypoint vector moved exactly α_w = 0.5 (its eligibilities are the draws, eq. 9).
    moved = np.linalg.norm(
        np.array(upd.theta_waypoints_after_m) - np.array(upd.theta_waypoints_before_m)
    )
    assert moved == pytest.approx(0.5, rel=1e-12)


def test_projection_keeps_power_parameters_in_bounds() -> None:
    # A large α_e and eligibilities that always point to more power, lower threshold; from
    # R_T = −15 dB, 10 epochs of ≈ 2.8 dB each reach the −40 dB bound.
    cfg = LearnerConfig(power_step=4.0, power_cliff_width=0.0, rt_init_db=-15.0)
    agent = make_agent("pgrl", cfg, seed=0)
    agent.start_run(toy.problem())
    for t in range(40):
        agent.propose()
        k = t % 4
        upd = agent.observe(_report(t, [100.0 - 10.0 * k], 50.0, [(float(k), -float(k))]))
        p, rt = upd.theta_power_after[0]
        assert 0.0 <= p <= 1.0 and -40.0 <= rt <= 40.0
    assert agent.theta_power[0, 1] == -40.0 and agent.theta_power[0, 0] == 1.0
    for t in range(40, 160):  # now reward less power and a higher threshold (30 epochs)
        agent.propose()
        k = t % 4
        upd = agent.observe(_report(t, [100.0 - 10.0 * k], 50.0, [(-float(k), float(k))]))
        p, rt = upd.theta_power_after[0]
        assert 0.0 <= p <= 1.0 and -40.0 <= rt <= 40.0
    assert agent.theta_power[0, 0] == 0.0 and agent.theta_power[0, 1] == 40.0


def test_reference_and_half_power_proposals() -> None:
    prob = _three_nodes()
    ref = make_agent("reference", LearnerConfig(), seed=0)
    ref.start_run(prob)
    p = ref.propose()
    assert not p.learning_autopilot
    assert p.waypoints_m == ((30.0, 5.0), (10.0, 10.0), (20.0, 30.0))
    assert all(
        pp.p_target_frac == 1.0 and pp.sigma_frac == 0.0 and pp.rt_db == -math.inf for pp in p.power
    )
    half = make_agent("half-power", LearnerConfig(), seed=0)
    half.start_run(prob)
    q = half.propose()
    assert q.learning_autopilot and len(q.power) == 3 and len(q.waypoints_m) == 3
    assert all(
        pp.p_target_frac == 0.5 and pp.sigma_frac == 0.0 and pp.rt_db == -math.inf for pp in q.power
    )
    assert q.waypoints_m != p.waypoints_m  # σ_w = 1 exploration


def test_meta_steps_every_non_epoch_trial_on_every_node() -> None:
    prob = _three_nodes()
    # α_e constant, R_T's μ-component in the paper's common length (κ = 1: |step| = α_e).
    cfg = LearnerConfig(power_cliff_width=0.0, meta_rt_scale_db=1.0)
    agent = make_agent("pgrl-mu", cfg, seed=2)
    agent.start_run(prob)
    assert agent.steering
    rewards = []
    for t in range(8):
        agent.propose()
        upd = agent.observe(
            _report(
                t,
                [100.0 + t, 50.0, 20.0 * t],
                150.0,
                [(0.3 * t, -0.1), (-0.2, 0.1 * t), (0.1, 0.2)],
            )
        )
        rewards.append(upd.reward)
        if t > 0:  # every trial closes the μ-step of the one before: r_μ = r_i − r_{i−1}
            assert upd.metareward == pytest.approx(rewards[-1] - rewards[-2], rel=1e-12)
        if t % 4 == 3:
            assert upd.epoch_step and upd.meta_step is None
        else:
            assert not upd.epoch_step
            np.testing.assert_allclose(np.linalg.norm(upd.meta_step, axis=1), [0.3] * 3)
    run = agent.end_run()
    assert run.mu_steps == 7  # 8 trials, the last step has no following reward
    step = np.linalg.norm(np.array(run.theta_meta_after) - np.array(run.theta_meta_before))
    assert step == pytest.approx(0.3, rel=1e-12)  # α_μ


def test_autodetect_gating_and_transfer_start() -> None:
    auto = make_agent("autodetect", LearnerConfig(), seed=0)
    auto.start_run(toy.problem())
    assert not auto.steering and auto.quality == 0.0
    trans = make_agent("transfer", LearnerConfig(), seed=0)
    trans.start_run(toy.problem())
    assert trans.steering and trans.quality == 0.1
    np.testing.assert_array_equal(trans.theta_meta, [[1.70, -1.16], [-1.61, 1.34]])
    # A quality ≤ 0 stops a gated metapolicy from steering the next run.
    low = Agent.from_state({**trans.state(), "quality": -0.05, "run": None})
    low.start_run(toy.problem())
    assert not low.steering


def test_autodetect_learns_from_pgrl_steps_while_not_steering() -> None:
    prob = toy.problem()
    agent = make_agent("autodetect", LearnerConfig(), seed=4)
    agent.start_run(prob)
    _drive(agent, prob, np.random.default_rng(0), 40)
    run = agent.end_run()
    assert run.mu_steps == 9  # PGRL steps after trials 4, 8, …, 36 have a following reward
    assert run.theta_meta_after != run.theta_meta_before


def test_misuse_is_refused() -> None:
    with pytest.raises(ValueError, match="unknown algorithm"):
        make_agent("ppo", LearnerConfig(), seed=0)
    agent = make_agent("pgrl", LearnerConfig(), seed=0)
    with pytest.raises(ValueError, match="start_run"):
        agent.propose()
    agent.start_run(toy.problem())
    with pytest.raises(ValueError, match="propose"):
        agent.observe(_report(0, [1.0], 10.0))
    agent.propose()
    with pytest.raises(ValueError, match="nodes"):
        agent.observe(_report(0, [1.0, 2.0], 10.0))
    with pytest.raises(ValueError):
        dataclasses.replace(toy.problem(), tour_order=(0, 0))


def test_trial_update_is_json_able() -> None:
    prob = toy.problem()
    agent = make_agent("transfer", LearnerConfig(), seed=1)
    agent.start_run(prob)
    upd = [u for _, u in _drive(agent, prob, np.random.default_rng(0), 5)]
    text = json.dumps([u.as_dict() for u in upd], allow_nan=False)
    assert json.loads(text)[3]["epoch_step"] is True
    assert json.dumps(agent.end_run().as_dict(), allow_nan=False)


@pytest.mark.parametrize("normalised", [True, False])
def test_meta_step_scaling_of_the_rt_component(normalised: bool) -> None:
    # Same seed, same reports: the μ-draws u are identical, so the applied steps differ only by
    # the scaling. Normalised: Δθ = α_e·u/|u| then R_T × κ; proportional: Δθ = α_e·u, R_T × κ.
    kappa_db = 10.0
    steps = {}
    for scale in (1.0, kappa_db):
        cfg = LearnerConfig(
            meta_rt_scale_db=scale, meta_step_normalised=normalised, power_cliff_width=0.0
        )
        agent = make_agent("pgrl-mu", cfg, seed=5)
        agent.start_run(toy.problem())
        agent.propose()
        steps[scale] = np.array(agent.observe(_report(0, [900.0], 60.0)).meta_step)
    base, scaled = steps[1.0], steps[kappa_db]
    assert base.shape == (1, 2) and np.all(base != 0.0)
    np.testing.assert_allclose(scaled[:, 0], base[:, 0], rtol=1e-15)
    np.testing.assert_allclose(scaled[:, 1], kappa_db * base[:, 1], rtol=1e-15)
    if normalised:
        np.testing.assert_allclose(np.linalg.norm(base, axis=1), [0.3], rtol=1e-12)
    else:
        # α_e·u with u ~ N(tanh(0), σ_μ = 0.2): |Δθ| is 0.3·|u|, far below 0.3 for Θ = 0.
        assert np.linalg.norm(base) < 0.3 * 4 * 0.2 * math.sqrt(2)


@pytest.mark.parametrize("algorithm", ALGORITHMS)
def test_greedy_proposal_is_the_mean_policy_and_changes_nothing(algorithm: str) -> None:
    prob = toy.problem()
    # No exploit margin: the mean policy itself (the margin's rules: test_learning_exploit.py).
    agent = make_agent(algorithm, LearnerConfig(exploit_margin=None), seed=5)
    agent.start_run(prob)
    _drive(agent, prob, np.random.default_rng(6), 9)
    before = agent.state()
    greedy = agent.greedy_proposal()
    assert agent.state() == before  # no draw, no pending proposal, no learning
    assert greedy.waypoints_m == tuple(tuple(w) for w in agent.theta_waypoints_m.tolist())
    assert all(pp.sigma_frac == 0.0 for pp in greedy.power)
    flown = agent.propose().power
    mean = algorithm not in ("reference", "half-power")  # their power has no noise
    assert [(pp.p_target_frac, pp.rt_db) for pp in greedy.power] == [
        (truncated_normal_mean(pp.p_target_frac, 0.2) if mean else pp.p_target_frac, pp.rt_db)
        for pp in flown
    ]
    assert greedy.learning_autopilot == (algorithm != "reference")


def test_a_state_saved_before_the_step_rule_setting_resumes_plain() -> None:
    agent = make_agent("pgrl-mu", LearnerConfig(), seed=1)
    old = agent.state()
    del old["config"]["meta_step_rule"]
    assert Agent.from_state(old).config.meta_step_rule == "plain"
    assert Agent.from_state(agent.state()).config.meta_step_rule == "natural"
    with pytest.raises(ValueError, match="meta_step_rule: 'newton' is not one of natural, plain"):
        LearnerConfig(meta_step_rule="newton")


@pytest.mark.parametrize(("q0", "freeze"), [(0.9, True), (0.9, False), (-1.0, True)])
def test_transfer_keeps_theta_when_a_run_lowers_its_quality(q0: float, freeze: bool) -> None:
    prob = toy.problem()
    # The shared cliff width: this toy run then scores below q0 (with Transfer's own width 1 its
    # one scored comparison agrees, q_run = 1, and q0 = 0.9 would rise).
    cfg = LearnerConfig(transfer_freeze_on_quality_drop=freeze, transfer_cliff_width=None)
    agent = Agent.from_state({**make_agent("transfer", cfg, seed=4).state(), "quality": q0})
    agent.start_run(prob)
    _drive(agent, prob, np.random.default_rng(7), 40)
    run = agent.end_run()
    dropped = run.quality < q0  # q = 0.9·q0 + 0.1·q_run, q_run in [-1, 1]: never below -1
    assert dropped == (q0 > 0)
    assert run.mu_steps > 0
    kept = run.theta_meta_after == run.theta_meta_before
    assert kept == (freeze and dropped)
    if kept:
        np.testing.assert_array_equal(agent.theta_meta, [[1.70, -1.16], [-1.61, 1.34]])


@pytest.mark.parametrize(
    ("s_mu", "alpha"), [(0.5, 0.3), (0.8, 0.3 * 0.4), (0.99, 0.3 * 0.1), (1.2, 0.3)]
)
def test_power_step_shrinks_on_the_approach_to_the_cliff(s_mu: float, alpha: float) -> None:
    # w = 0.5: α_e·clip((1 − s_μ)/0.5, 0.1, 1) after a tour short of d_max, α_e after an overrun.
    prob = toy.problem()
    cfg = LearnerConfig(meta_rt_scale_db=1.0)  # κ = 1: the μ-step's length is α itself
    assert cfg.power_cliff_width == 0.5 and cfg.power_cliff_floor == 0.1  # the defaults
    agent = make_agent("pgrl-mu", cfg, seed=5)
    agent.start_run(prob)
    agent.propose()
    meta = agent.observe(_report(0, [900.0], s_mu * prob.d_max_m)).meta_step
    assert np.linalg.norm(meta) == pytest.approx(alpha, rel=1e-12)
    for t in range(1, 4):  # the epoch's last trial sets PGRL's step length
        agent.propose()
        upd = agent.observe(_report(t, [900.0 + t], s_mu * prob.d_max_m, [(1.0 + t, 0.5)]))
    assert upd.epoch_step
    assert np.linalg.norm(upd.pgrl_power_step) == pytest.approx(alpha, rel=1e-12)
    # The paper's constant α_e (PAPER_LITERAL: w = 0).
    paper_alpha = LearnerConfig(power_cliff_width=0.0, meta_rt_scale_db=1.0)
    agent = make_agent("pgrl-mu", paper_alpha, seed=5)
    agent.start_run(prob)
    agent.propose()
    meta = agent.observe(_report(0, [900.0], s_mu * prob.d_max_m)).meta_step
    assert np.linalg.norm(meta) == pytest.approx(0.3, rel=1e-12)


@pytest.mark.parametrize(
    ("s_mu", "alpha"), [(0.3, 0.3 * 0.7), (0.8, 0.3 * 0.2), (0.95, 0.3 * 0.1), (1.2, 0.3)]
)
def test_transfer_steps_in_proportion_to_the_unused_range(s_mu: float, alpha: float) -> None:
    # transfer_cliff_width = 1: α_e·clip(1 − s_μ, 0.1, 1); the other learners keep w = 0.5.
    prob = toy.problem()
    cfg = LearnerConfig(meta_rt_scale_db=1.0)  # the applied step's length is then α exactly
    assert cfg.transfer_cliff_width == 1.0 and cfg.power_cliff_width == 0.5  # the defaults
    lengths = {}
    for algorithm, config in [
        ("transfer", cfg),
        ("pgrl-mu", cfg),
        ("transfer", dataclasses.replace(cfg, transfer_cliff_width=None)),  # older states
    ]:
        agent = make_agent(algorithm, config, seed=6)
        agent.start_run(prob)
        assert agent.steering  # eq. 22 steers Transfer from its first trial
        agent.propose()
        meta = agent.observe(_report(0, [900.0], s_mu * prob.d_max_m)).meta_step
        lengths[algorithm, config.transfer_cliff_width] = float(np.linalg.norm(meta))
    assert lengths["transfer", 1.0] == pytest.approx(alpha, rel=1e-12)
    shared = 0.3 if s_mu >= 1.0 else 0.3 * min(1.0, max(0.1, (1.0 - s_mu) / 0.5))
    assert lengths["pgrl-mu", 1.0] == pytest.approx(shared, rel=1e-12)
    assert lengths["transfer", None] == pytest.approx(shared, rel=1e-12)


def test_a_negative_transfer_cliff_width_is_refused() -> None:
    with pytest.raises(ValueError, match="transfer_cliff_width: must be ≥ 0 or null"):
        LearnerConfig(transfer_cliff_width=-0.5)


def test_run_state_evolve_is_dataclasses_replace() -> None:
    # RunState.evolve stands in for dataclasses.replace on the per-trial path: the same record
    # for every field changed, and a misspelt field refused, not dropped.
    problem = toy.problem()
    agent = make_agent("pgrl-mu", LearnerConfig(trials_per_epoch=3), seed=5)
    agent.start_run(problem)
    _drive(agent, problem, np.random.default_rng(1), 7)
    agent.propose()
    run = agent._active()
    assert run.pending is not None and run.epoch_r and run.mu_steps
    _drive(agent, problem, np.random.default_rng(2), 5)
    later = dataclasses.replace(agent._active(), problem=_three_nodes(), steering=False)
    assert sum(getattr(later, f.name) != getattr(run, f.name) for f in dataclasses.fields(run)) > 10
    for f in dataclasses.fields(run):
        other = getattr(later, f.name)
        changed = run.evolve(**{f.name: other})
        assert changed == dataclasses.replace(run, **{f.name: other})
        assert getattr(changed, f.name) is other
    assert run.evolve() == run and run.evolve() is not run
    with pytest.raises(TypeError, match="no field"):
        run.evolve(thetap=run.theta_p)


def test_proposal_powers_follow_the_config_and_theta() -> None:
    # The proposal's power policies are remade when θ_p or the config changes (the cache).
    problem = toy.problem()
    agent = make_agent("pgrl", LearnerConfig(trials_per_epoch=2), seed=3)
    agent.start_run(problem)
    env = np.random.default_rng(2)
    first = agent.propose().power
    agent.observe(toy.fly(agent.propose(), problem.d_max_m, 0, rng=env))
    assert agent.propose().power == first  # θ_p moves only at the epoch's end
    agent.observe(toy.fly(agent.propose(), problem.d_max_m, 1, rng=env))
    moved = agent.propose().power
    assert [(p.p_target_frac, p.rt_db) for p in moved] == [tuple(r) for r in agent.theta_power]
    assert moved != first
    agent.config = dataclasses.replace(agent.config, power_sigma_frac=0.05)
    assert {p.sigma_frac for p in agent.propose().power} == {0.05}


def test_transfer_starts_r_t_at_its_own_start() -> None:
    # transfer_rt_init_db (−15 dB) for Transfer, rt_init_db (−10 dB) for every other learner;
    # None (older states, the paper-literal configuration) = rt_init_db.
    cfg = LearnerConfig()
    assert (cfg.rt_init_db, cfg.transfer_rt_init_db) == (-10.0, -15.0)  # the defaults
    starts = {}
    for algorithm, config in [
        ("transfer", cfg),
        ("pgrl", cfg),
        ("pgrl-mu", cfg),
        ("autodetect", cfg),
        ("transfer", dataclasses.replace(cfg, transfer_rt_init_db=None)),
        ("transfer", dataclasses.replace(cfg, rt_init_db=-30.0, transfer_rt_init_db=None)),
    ]:
        agent = make_agent(algorithm, config, seed=6)
        agent.start_run(_three_nodes())
        theta_p = agent.theta_power
        np.testing.assert_array_equal(theta_p[:, 0], [1.0, 1.0, 1.0])
        starts[algorithm, config.rt_init_db, config.transfer_rt_init_db] = theta_p[:, 1].tolist()
    assert starts == {
        ("transfer", -10.0, -15.0): [-15.0] * 3,
        ("pgrl", -10.0, -15.0): [-10.0] * 3,
        ("pgrl-mu", -10.0, -15.0): [-10.0] * 3,
        ("autodetect", -10.0, -15.0): [-10.0] * 3,
        ("transfer", -10.0, None): [-10.0] * 3,
        ("transfer", -30.0, None): [-30.0] * 3,
    }
