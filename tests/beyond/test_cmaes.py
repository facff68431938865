"""CMA-ES baseline: the search box layout, proposals, the Agent protocol and its lab lanes."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from ferry_gcs.experiments.cmaes import (
    LAB_ALGORITHM_ORDER,
    CmaesAgent,
    CmaesConfig,
    SearchBox,
    initial_params,
    make_lab_agent,
    proposal_from_params,
    search_box,
)
from ferry_gcs.experiments.protocols import ALGORITHM_ORDER, protocol
from ferry_gcs.experiments.runner import run_lab
from ferry_gcs.learning import Agent, LearnerConfig, NodeReport, ProblemInfo, TourReport


def _info(n: int = 2) -> ProblemInfo:
    # Two nodes visited in reverse order: waypoints follow the tour, power the mission order.
    return ProblemInfo(
        node_ids=tuple(f"n{j + 1}" for j in range(n)),
        tour_order=tuple(reversed(range(n))),
        initial_waypoints_m=np.arange(2.0 * n).reshape(n, 2),
        d_max_m=100.0,
        reference_energy_j=4000.0,
    )


def _report(
    energy_j: list[float], length_m: float = 50.0, *, aborted: bool = False, tour_id: int = 0
) -> TourReport:
    nodes = tuple(
        NodeReport(energy_j=e, delivered_bits=20.0, req_bits=20.0, eligibility=(0.0, 0.0))
        for e in energy_j
    )
    return TourReport(
        tour_id=tour_id,
        length_m=length_m,
        duration_s=length_m,
        nodes=nodes,
        failsafe=False,
        aborted=aborted,
    )


def test_search_box_layout_and_bounds() -> None:
    box = SearchBox(n_waypoints=2, n_nodes=2, waypoint_box_m=10.0)
    # Layout [x1 y1 x2 y2 | P1 P2 | RT1 RT2]: ±10 m, [0, 1], [-40, 40] dB.
    np.testing.assert_array_equal(box.lower, [-10, -10, -10, -10, 0, 0, -40, -40])
    np.testing.assert_array_equal(box.upper, [10, 10, 10, 10, 1, 1, 40, 40])
    x = np.array([1.0, -2.0, 3.0, 4.0, 0.25, 0.75, -30.0, 5.0])
    offsets, p, rt = box.split(x)
    np.testing.assert_array_equal(offsets, [[1.0, -2.0], [3.0, 4.0]])
    np.testing.assert_array_equal(p, [0.25, 0.75])
    np.testing.assert_array_equal(rt, [-30.0, 5.0])
    np.testing.assert_array_equal(box.join(offsets, p, rt), x)
    # z = (x - lo) / (hi - lo): 1 m of a 20 m side is 0.55; -30 dB of [-40, 40] is 0.125.
    z = box.normalise(x)
    assert z[0] == pytest.approx(0.55) and z[6] == pytest.approx(0.125)
    np.testing.assert_allclose(box.denormalise(z), x, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(box.clip(np.full(8, 99.0)), box.upper)
    with pytest.raises(ValueError, match="shape"):
        box.split(np.zeros(7))


def test_initial_params_are_where_the_learners_start() -> None:
    cfg = LearnerConfig()
    box = search_box(_info(), cfg, waypoint_box_m=5.0)
    # The learners' start: P_target 1, R_T from rt_init_db (−10 dB by default since session 6).
    assert cfg.rt_init_db == -10.0
    np.testing.assert_array_equal(initial_params(box, cfg), [0, 0, 0, 0, 1.0, 1.0, -10.0, -10.0])


def test_proposal_without_waypoint_noise_is_assumed_plus_offset() -> None:
    cfg = LearnerConfig(waypoint_sigma_m=0.0)
    info = _info()
    box = search_box(info, cfg, waypoint_box_m=10.0)
    x = np.array([1.0, -2.0, 30.0, 4.0, 0.5, 2.0, -50.0, 5.0])  # out of box: clipped
    prop = proposal_from_params(x, box, info, cfg, rng=np.random.default_rng(0))
    # assumed waypoints [[0,1],[2,3]] + offsets [[1,-2],[10 (clipped),4]]
    assert prop.waypoints_m == ((1.0, -1.0), (12.0, 7.0))
    assert [(p.p_target_frac, p.rt_db) for p in prop.power] == [(0.5, -40.0), (1.0, 5.0)]
    assert {p.sigma_frac for p in prop.power} == {0.2} and prop.learning_autopilot


def test_proposal_waypoint_noise_has_sigma_w() -> None:
    cfg = LearnerConfig(waypoint_sigma_m=2.0)
    info = _info(1)
    box = search_box(info, cfg, waypoint_box_m=10.0)
    rng = np.random.default_rng(3)
    u = np.array(
        [
            proposal_from_params(np.zeros(4), box, info, cfg, rng=rng).waypoints_m[0]
            for _ in range(4000)
        ]
    )
    # Mean ≈ assumed (0, 1) and std ≈ σ_w = 2; 4000 draws: standard error of the mean 0.03.
    np.testing.assert_allclose(u.mean(axis=0), [0.0, 1.0], atol=0.12)
    np.testing.assert_allclose(u.std(axis=0), [2.0, 2.0], rtol=0.05)


def test_agent_protocol_generation_cycle_and_aborts() -> None:
    agent = CmaesAgent(LearnerConfig(), seed=7, cma_config=CmaesConfig(popsize=4))
    agent.start_run(_info())
    first = agent.propose()
    assert agent.propose() is first  # idempotent until observed
    up = agent.observe(_report([100.0, 50.0], aborted=True))
    assert up.aborted and up.reward is None and agent.propose() is first  # retried as is
    seen = []
    for t in range(4):
        prop = agent.propose()
        seen.append(prop.power[0].rt_db)
        up = agent.observe(_report([100.0 + t, 50.0], length_m=101.0))
        # eq. (7): -(1 m overrun ** 3 + 150 + t)
        assert up.reward == pytest.approx(-(1.0 + 150.0 + t))
        assert up.epoch_step == (t == 3) and up.trial == t + 1
    assert len(set(seen)) == 4  # four distinct candidates in the generation
    assert up.theta_power_before != up.theta_power_after  # the tell moved the mean
    run = agent.end_run()
    assert run.trials == 4 and run.quality == 0.0
    assert agent.quality == 0.0 and np.array_equal(agent.theta_meta, np.zeros((2, 2)))
    with pytest.raises(ValueError, match="start_run"):
        agent.propose()


def test_reward_uses_the_problem_s_node_weights() -> None:
    info = dataclasses.replace(_info(), node_weights=(2.0, 0.0))
    agent = CmaesAgent(LearnerConfig(), seed=1)
    agent.start_run(info)
    agent.propose()
    # eq. (7) with φ = (2, 0): -(2 × 100 + 0 × 50), no overrun at d = 50 < d_max = 100.
    assert agent.observe(_report([100.0, 50.0])).reward == -200.0


def test_agent_is_seeded_and_leaves_numpy_global_state_alone() -> None:
    def proposals(seed: int) -> list:
        agent = CmaesAgent(LearnerConfig(), seed=seed)
        agent.start_run(_info())
        out = []
        for t in range(8):
            out.append(agent.propose())
            agent.observe(_report([float(t), 1.0]))
        return out

    np.random.seed(1)  # noqa: NPY002 (checking that cma never touches it)
    state = np.random.get_state()  # noqa: NPY002
    a = proposals(11)
    assert np.random.get_state()[1].tolist() == state[1].tolist()  # noqa: NPY002
    np.random.seed(2)  # noqa: NPY002
    assert proposals(11) == a
    assert proposals(12) != a


def test_cmaes_finds_a_scripted_optimum() -> None:
    # A scripted world: energy = 1000·(P_target − 0.3)² + 0.1·(R_T − 10)² per node, length fixed
    # inside d_max, so the optimum of eq. (7) is P_target = 0.3, R_T = 10 dB.
    agent = CmaesAgent(LearnerConfig(), seed=5, cma_config=CmaesConfig(popsize=6, sigma0=0.2))
    agent.start_run(_info(1))
    for t in range(240):
        p = agent.propose().power[0]
        energy = 1000.0 * (p.p_target_frac - 0.3) ** 2 + 0.1 * (p.rt_db - 10.0) ** 2
        agent.observe(_report([energy], tour_id=t))
    _, p_target, rt_db = agent._run["box"].split(agent.mean_params)
    assert abs(p_target[0] - 0.3) < 0.03 and abs(rt_db[0] - 10.0) < 2.0
    # Started at [1, -30]: 0.7 and 40 dB away.


def test_make_lab_agent_dispatches() -> None:
    assert isinstance(make_lab_agent("cma-es", LearnerConfig(), seed=0), CmaesAgent)
    assert isinstance(make_lab_agent("pgrl", LearnerConfig(), seed=0), Agent)
    assert LAB_ALGORITHM_ORDER[:-1] == ALGORITHM_ORDER and LAB_ALGORITHM_ORDER[-1] == "cma-es"
    with pytest.raises(ValueError, match="unknown algorithm"):
        make_lab_agent("cma", LearnerConfig(), seed=0)


def test_the_lab_flies_cma_es_on_the_lab_s_problems_deterministically() -> None:
    spec = dataclasses.replace(protocol("single-node"), algorithms=("reference", "cma-es"))
    kw = {"seed": 4, "n_experiments": 2, "n_runs": 1, "n_trials": 3}
    lab = run_lab(spec, search_runs=0, **kw)
    ref_only = run_lab(dataclasses.replace(spec, algorithms=("reference",)), search_runs=0, **kw)
    # Same problems: the Reference tours are identical to a Reference-only lab's, bit for bit.
    np.testing.assert_array_equal(lab.reference_energy_j, ref_only.reference_energy_j)
    np.testing.assert_array_equal(lab.d_max_m, ref_only.d_max_m)
    cma_e = lab.energy_j[:, 1]
    assert cma_e.shape == (2, 1, 3) and np.all(cma_e > 0)
    # cma-es searches: its three tours are not the Reference's tour three times over.
    assert not np.allclose(cma_e, lab.energy_j[:, 0])
    # Experiment 0 does not depend on which other experiments share its batches (and a second
    # call with the same seed repeats it exactly).
    alone = run_lab(spec, search_runs=0, **{**kw, "n_experiments": 1})
    np.testing.assert_array_equal(alone.energy_j[0], lab.energy_j[0])
    np.testing.assert_array_equal(alone.length_m[0], lab.length_m[0])


def test_config_is_checked() -> None:
    with pytest.raises(ValueError, match="popsize"):
        CmaesConfig(popsize=1)
    with pytest.raises(ValueError, match="sigma0"):
        CmaesConfig(sigma0=0.0)
    with pytest.raises(ValueError, match="waypoint_box_m"):
        CmaesConfig(waypoint_box_m=math.inf)


def test_cma_es_seeds_are_the_job_tree_s_last_algorithm_child() -> None:
    from ferry_gcs.experiments.job import experiment_streams

    js = experiment_streams(3, 4, 2, 5)
    i, n = LAB_ALGORITHM_ORDER.index("cma-es"), len(LAB_ALGORITHM_ORDER)
    # SeedSequence(3).spawn(4)[2] → children (problems 0, learners 1, flights 2); cma-es comes
    # after the paper's algorithms and the Reference flight stream after every algorithm's.
    assert i == len(ALGORITHM_ORDER) == n - 1
    assert js.learners[i].spawn_key == (2, 1, i) and js.flights[i].spawn_key == (2, 2, i)
    assert js.reference.spawn_key == (2, 2, n)
    assert [s.spawn_key for s in js.problems] == [(2, 0, r) for r in range(5)]


def test_adding_cma_es_moves_no_other_lane() -> None:
    # The lab runner seeds by LAB_ALGORITHM_ORDER and builds agents with make_lab_agent.
    spec = dataclasses.replace(protocol("single-node"), algorithms=("reference", "pgrl", "cma-es"))
    kw = {"seed": 6, "n_experiments": 2, "n_runs": 1, "n_trials": 3}
    before = run_lab(
        dataclasses.replace(spec, algorithms=("reference", "pgrl")), search_runs=0, **kw
    )
    lab = run_lab(spec, search_runs=0, **kw)
    assert np.all(lab.energy_j[:, 2] > 0)
    np.testing.assert_array_equal(lab.energy_j[:, :2], before.energy_j)
    np.testing.assert_array_equal(lab.reference_energy_j, before.reference_energy_j)
