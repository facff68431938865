"""The lab end to end: the real CLI, determinism across --jobs, seeding, the optimum search."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from ferry_gcs.cli import main
from ferry_gcs.experiments.lanes import plan_from_proposal, reference_plan, reports, tour_order
from ferry_gcs.experiments.optimum import best_policy_energy, shannon_efficiency
from ferry_gcs.experiments.protocols import paper_radio, protocol
from ferry_gcs.experiments.runner import run_lab
from ferry_gcs.experiments.summary import summarise
from ferry_gcs.learning import LearnerConfig, make_agent
from ferry_gcs.learning.config import PAPER_LITERAL
from sitl_sim.core import RadioSpec, ServiceMode, TourPlan, fly_tours
from sitl_sim.core.problems import generate_problem

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
WINDOW_KEYS = {"energy_ratio", "length_ratio", "overrun_fraction"}


@pytest.fixture(scope="module")
def smoke(tmp_path_factory: pytest.TempPathFactory) -> tuple[int, Path]:
    out = tmp_path_factory.mktemp("smoke")
    code = main(["experiment", "single-node", "--experiments", "2", "--runs", "10",
                 "--trials", "10", "--seed", "11", "--out", str(out), "--quiet"])  # fmt: skip
    return code, out


def test_smoke_run_writes_results_summary_and_plots(smoke: tuple[int, Path]) -> None:
    code, out = smoke
    assert code == 0
    body: dict[str, Any] = json.loads((out / "results.json").read_text())
    algos = ["reference", "half-power", "pgrl", "pgrl-mu", "autodetect", "cma-es"]
    assert body["algorithms"] == algos
    assert (body["experiments"], body["runs"], body["trials"]) == (2, 10, 10)
    assert body["windows"] == {
        "runs": {"early": [1, 2], "late": [9, 10]},
        "trials": {"first20": [1, 2], "last21": [9, 10]},
    }
    for algo in algos:
        for runs in ("early", "late"):
            for trials in ("first20", "last21"):
                cell = body["summary"][algo][runs][trials]
                assert set(cell) == WINDOW_KEYS
                assert cell["energy_ratio"] > 0.0 and cell["length_ratio"] > 0.0
                assert 0.0 <= cell["overrun_fraction"] <= 1.0
                if algo == "reference":
                    # The Reference agent flies the Reference tour itself: exactly the same numbers.
                    assert cell == {
                        "energy_ratio": 1.0,
                        "length_ratio": 1.0,
                        "overrun_fraction": 0.0,
                    }
        assert len(body["curves"][algo]["late"]["energy_log2_ratio"]) == 10
        assert len(body["per_run"][algo]["quality"]) == 10
    # Half-power saves energy at once (docs/MODEL.md: ≈ 0.68 of Reference).
    assert 0.55 < body["summary"]["half-power"]["early"]["first20"]["energy_ratio"] < 0.8
    # The bounds are below everything flown; the oracle is below the Reference tour.
    b = body["bounds"]
    assert 0.0 < b["per_bit_ratio"] < b["flight_time_ratio"] < b["best_policy_ratio"] < 1.0
    assert b["oracle_on_reference_ratio"] < 1.0
    assert b["best_policy_problems"] == 2
    assert set(body["metapolicy"]) == {"pgrl-mu", "autodetect"}
    assert body["metapolicy"]["pgrl-mu"]["runs"] == [8, 10]
    assert body["cost_ratio"]["reference"]["late"]["last21"] == 1.0
    for name in (
        "energy_vs_trial",
        "length_vs_trial",
        "cost_vs_trial",
        "runs",
        "metapolicy",
        "trajectory",
    ):
        assert (out / f"{name}.png").read_bytes()[:8] == PNG_MAGIC
    assert set(body["plots"]) == {p.name for p in out.glob("*.png")}
    md = (out / "summary.md").read_text()
    assert "| pgrl-mu |" in md and "water-filling oracle" in md
    assert "## Exploit" in md and "## Learned metapolicy" in md
    z = body["metapolicy"]["pgrl-mu"]["zero_crossings"]
    assert len(z["p_target_crossing"]) == 2 and 0.0 <= z["p_target_shape"] <= 1.0
    assert body["exploit"]["reference"]["late"] == {
        "energy_ratio": 1.0,
        "length_ratio": 1.0,
        "overrun_fraction": 0.0,
        "overruns": 0,
        "tours": 4,
    }  # 2 experiments × runs 9-10
    assert len(body["spread"]["pgrl"]["energy_ratio"]["per_experiment"]) == 2


def test_algorithms_flag_flies_a_subset_with_the_same_numbers(
    smoke: tuple[int, Path], tmp_path: Path
) -> None:
    _, full_out = smoke
    code = main(["experiment", "single-node", "--experiments", "2", "--runs", "10",
                 "--trials", "10", "--seed", "11", "--out", str(tmp_path), "--quiet",
                 "--algorithms", "cma-es,pgrl"])  # fmt: skip
    assert code == 0
    sub = json.loads((tmp_path / "results.json").read_text())
    full = json.loads((full_out / "results.json").read_text())
    assert sub["algorithms"] == ["reference", "pgrl", "cma-es"]  # the protocol's order
    for algo in sub["algorithms"]:
        assert sub["summary"][algo] == full["summary"][algo], algo
    assert "--algorithms reference,pgrl,cma-es" in sub["command"]


def test_variants_and_paper_config_on_the_command_line(tmp_path: Path) -> None:
    code = main(["experiment", "single-node", "--experiments", "1", "--runs", "2",
                 "--trials", "8", "--seed", "2", "--out", str(tmp_path), "--quiet",
                 "--algorithms", "autodetect/paper,pgrl-mu/plain,autodetect",
                 "--search-runs", "0"])  # fmt: skip
    assert code == 0
    body = json.loads((tmp_path / "results.json").read_text())
    assert body["algorithms"] == ["reference", "pgrl-mu/plain", "autodetect", "autodetect/paper"]
    paper = tmp_path / "paper"
    assert (
        main(
            [
                "experiment",
                "single-node",
                "--experiments",
                "1",
                "--runs",
                "2",
                "--trials",
                "8",
                "--seed",
                "2",
                "--out",
                str(paper),
                "--quiet",
                "--algorithms",
                "autodetect",
                "--search-runs",
                "0",
                "--config",
                "paper",
            ]
        )
        == 0
    )
    lit = json.loads((paper / "results.json").read_text())
    assert lit["summary"]["autodetect"] == body["summary"]["autodetect/paper"]
    assert lit["command"].endswith("--config paper")


def test_unknown_algorithm_exits_2_with_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code = main(
        [
            "experiment",
            "transfer",
            "--out",
            str(tmp_path),
            "--quiet",
            "--algorithms",
            "pgrl,autodetect",
        ]
    )
    assert code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "'autodetect'" in err[0] and "transfer" in err[0]
    for bad, word in (("pgrl-mu/newton", "newton"), ("reference/plain", "reference/plain")):
        assert (
            main(
                [
                    "experiment",
                    "single-node",
                    "--out",
                    str(tmp_path),
                    "--quiet",
                    "--algorithms",
                    bad,
                ]
            )
            == 2
        )
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and word in err[0]


def test_bad_sizes_exit_2_with_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code = main(["experiment", "single-node", "--runs", "0", "--out", str(tmp_path), "--quiet"])
    assert code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--runs" in err[0] and "Traceback" not in err[0]


def test_jobs_do_not_change_the_results() -> None:
    spec = protocol("single-node")
    kw = {"seed": 5, "n_experiments": 3, "n_runs": 2, "n_trials": 6, "search_runs": 0}
    one = run_lab(spec, jobs=1, **kw)
    two = run_lab(spec, jobs=2, **kw)
    assert summarise(one)["summary"] == summarise(two)["summary"]
    for f in ("energy_j", "length_m", "quality", "theta_meta", "shannon_efficiency"):
        assert np.array_equal(getattr(one, f), getattr(two, f)), f


def test_an_algorithm_does_not_depend_on_its_companions() -> None:
    # Seeds come from the algorithm's fixed index, so pgrl flies the same tours alone or in company.
    full = protocol("single-node")
    alone = dataclasses.replace(full, algorithms=("reference", "pgrl"))
    kw = {"seed": 9, "n_experiments": 2, "n_runs": 2, "n_trials": 5, "search_runs": 0}
    a, b = run_lab(full, **kw), run_lab(alone, **kw)
    assert np.array_equal(a.energy_j[:, 2], b.energy_j[:, 1])
    assert np.array_equal(a.reference_energy_j, b.reference_energy_j)


def test_a_variant_lane_is_its_base_under_the_variant_config() -> None:
    # pgrl-mu/plain flies pgrl-mu with Θ's plain step on the base's own seeds: exactly the
    # numbers of pgrl-mu in a protocol whose config is plain, and the base lane is unchanged.
    base = dataclasses.replace(protocol("single-node"), algorithms=("reference", "pgrl-mu"))
    both = dataclasses.replace(base, algorithms=("reference", "pgrl-mu", "pgrl-mu/plain"))
    plain = protocol("single-node", meta_step_rule="plain")
    plain = dataclasses.replace(plain, algorithms=("reference", "pgrl-mu"))
    kw = {"seed": 3, "n_experiments": 2, "n_runs": 3, "n_trials": 12, "search_runs": 0}
    b, v, p = run_lab(base, **kw), run_lab(both, **kw), run_lab(plain, **kw)
    for f in ("energy_j", "length_m", "theta_meta", "exploit_energy_j"):
        assert np.array_equal(getattr(v, f)[:, 1], getattr(b, f)[:, 1]), f
        assert np.array_equal(getattr(v, f)[:, 2], getattr(p, f)[:, 1]), f
    # The two rules part after run 1's Θ update: the same first run, different Θ after it.
    assert np.array_equal(v.energy_j[:, 1, 0], v.energy_j[:, 2, 0])
    assert not np.allclose(v.theta_meta[:, 1, 0], v.theta_meta[:, 2, 0])


def test_the_paper_variant_flies_the_paper_nodes_too() -> None:
    # pgrl-mu/paper = pgrl-mu under PAPER_LITERAL AND eq. (13) as printed (PAPER_RADIO), in its
    # own lane: the same numbers as a protocol with both; the learner settings alone differ.
    both = dataclasses.replace(
        protocol("single-node"), algorithms=("reference", "pgrl-mu", "pgrl-mu/paper")
    )
    literal = protocol("single-node", **PAPER_LITERAL)
    literal = dataclasses.replace(literal, algorithms=("reference", "pgrl-mu"))
    kw = {"seed": 5, "n_experiments": 2, "n_runs": 2, "n_trials": 12, "search_runs": 0}
    v = run_lab(both, **kw)
    p = run_lab(dataclasses.replace(literal, radio=paper_radio(None)), **kw)
    config_only = run_lab(literal, **kw)
    assert paper_radio(None).sigmoid_noise is False and RadioSpec().sigmoid_noise is True
    for f in ("energy_j", "length_m", "theta_meta", "exploit_energy_j"):
        assert np.array_equal(getattr(v, f)[:, 2], getattr(p, f)[:, 1]), f
    assert not np.array_equal(config_only.energy_j[:, 1], p.energy_j[:, 1])
    assert np.array_equal(v.reference_energy_j, p.reference_energy_j)


def test_exploit_lanes_fly_each_learned_mean_policy() -> None:
    spec = dataclasses.replace(
        protocol("single-node"), algorithms=("reference", "half-power", "pgrl")
    )
    kw = {"seed": 8, "n_experiments": 2, "n_runs": 2, "n_trials": 16, "search_runs": 0}
    lab = run_lab(spec, **kw)
    # Reference's mean policy is the Reference tour itself.
    np.testing.assert_array_equal(lab.exploit_energy_j[:, 0], lab.reference_energy_j)
    np.testing.assert_array_equal(lab.exploit_length_m[:, 0], lab.reference_length_m)
    # Half-power at σ = 0 with its learned waypoints: no draw, so every learner's exploit tour
    # can be flown again from its plan (here: the same numbers through a fresh lab).
    again = run_lab(spec, **kw)
    np.testing.assert_array_equal(again.exploit_energy_j, lab.exploit_energy_j)
    body = summarise(lab)
    x = body["exploit"]["pgrl"]["late"]
    assert x["tours"] == 2 and 0 <= x["overruns"] <= 2
    assert x["energy_ratio"] == pytest.approx(float(lab.exploit_energy_ratio[:, 2, 1].mean()))
    # Without exploration noise the learned PGRL policy spends less than its noisy trials.
    assert lab.exploit_energy_ratio[:, 2].mean() < lab.energy_ratio[:, 2, :, -4:].mean()


def test_protocol_radio_reaches_every_problem() -> None:
    # Protocol.radio: eq. 14 as printed vs the exact score (the default). Reference and
    # Half-power draw nothing (σ = 0): identical. PGRL's first epoch flies the same tours (same
    # draws), then learns from different eligibilities: its later tours differ.
    base = dataclasses.replace(
        protocol("single-node"), algorithms=("reference", "half-power", "pgrl")
    )
    printed = dataclasses.replace(base, radio=RadioSpec(truncated_eligibility=False))
    kw = {"seed": 4, "n_experiments": 2, "n_runs": 1, "n_trials": 12, "search_runs": 0}
    a, b = run_lab(base, **kw), run_lab(printed, **kw)
    assert np.array_equal(a.energy_j[:, :2], b.energy_j[:, :2])
    assert np.array_equal(a.energy_j[:, 2, :, :4], b.energy_j[:, 2, :, :4])
    assert not np.array_equal(a.energy_j[:, 2, :, 4:], b.energy_j[:, 2, :, 4:])


def test_lane_translation_round_trip() -> None:
    # Five-node presets go nearest-neighbour over the assumed positions; the Reference agent's
    # proposal must give exactly the Reference plan, and the report keeps world = mission order.
    problem = generate_problem("five-node", rng=np.random.default_rng(4))
    order = tour_order(problem)
    assert sorted(order) == list(range(5)) and order != tuple(range(5))
    agent = make_agent("reference", LearnerConfig(), seed=1)
    from ferry_gcs.experiments.lanes import problem_info

    agent.start_run(problem_info(problem, d_max_m=500.0, reference_energy_j=1.0))
    plan = plan_from_proposal(agent.propose(), order, d_max_m=500.0)
    ref = reference_plan(problem)
    assert plan.mode is ServiceMode.REFERENCE
    assert np.array_equal(plan.waypoints_m, ref.waypoints_m)
    assert np.array_equal(plan.served_node, ref.served_node)
    batch = fly_tours([problem.world] * 2, [plan, ref], [np.random.default_rng(0)] * 2)
    assert np.array_equal(batch.energy_j[0], batch.energy_j[1])
    rep = reports(batch, [[n.req_bits for n in problem.world.nodes]] * 2, [7, 8])
    assert [n.req_bits for n in rep[0].nodes] == list(problem.req_bits)
    assert rep[1].tour_id == 8
    assert [n.energy_j for n in rep[0].nodes] == batch.energy_j[0].tolist()


def test_best_policy_beats_half_power_and_flights_are_shannon_bounded() -> None:
    problem = generate_problem("single-node", rng=np.random.default_rng(21))
    world = problem.world
    ref = fly_tours([world], [reference_plan(problem)], [np.random.default_rng(0)], record=True)
    d_max = 2.0 * float(ref.length_m[0])
    best = best_policy_energy(problem, d_max)
    half = TourPlan(waypoints_m=np.array([world.nodes[0].position_m]), served_node=np.array([0]),
                    mode=ServiceMode.LEARNING, p_target_frac=np.array([0.5]),
                    rt_db=np.array([-np.inf]), sigma_frac=np.array([0.0]),
                    phi_per_db=np.array([1.0]), d_max_m=d_max)  # fmt: skip
    hp = fly_tours([world], [half], [np.random.default_rng(0)], record=True)
    # Half-power at the true node is (nearly) a grid point (0.5, −40 dB); the search must beat it.
    assert best.length_m <= d_max
    assert best.energy_j < 0.9 * float(hp.energy_j.sum())
    assert best.energy_j < float(ref.energy_j.sum())
    # E_oracle/E_flown: in (0, 1] for both flights (the flown schedule is feasible for the oracle).
    for batch in (ref, hp):
        eff = shannon_efficiency(batch.trajectories, [world], batch.energy_j.sum(axis=1))
        assert 0.1 < eff[0] <= 1.0 + 1e-9


def test_lab_lanes_agree_with_the_general_bridge() -> None:
    # lanes.py is bridge.py's fast path for presets (mission order = world order); same plans,
    # same reports, for a five-node problem with nearest-neighbour order and a learning proposal.
    from ferry_gcs.config.schema import MissionNode, MissionSpec, Origin, TourOrder
    from ferry_gcs.experiments import bridge
    from ferry_gcs.experiments.lanes import problem_info

    problem = generate_problem("five-node", rng=np.random.default_rng(12))
    world = problem.world
    mission = MissionSpec(
        name="five",
        origin=Origin(lat_deg=0.0, lon_deg=0.0, alt_m=0.0),
        altitude_m=3.0,
        start_m=world.start_m,
        end_m=world.end_m,
        order=TourOrder.NEAREST,
        d_max_m=600.0,
        nodes=tuple(
            MissionNode(id=n.id, assumed_position_m=a, req_bits=n.req_bits)
            for n, a in zip(world.nodes, problem.assumed_positions_m, strict=True)
        ),
    )
    assert mission.tour_order == tour_order(problem)
    agent = make_agent("pgrl", LearnerConfig(), seed=3)
    agent.start_run(problem_info(problem, d_max_m=600.0, reference_energy_j=1.0))
    proposal = agent.propose()
    mine = plan_from_proposal(proposal, tour_order(problem), d_max_m=600.0)
    theirs = bridge.plan_from_proposal(mission, world, proposal, d_max_m=600.0)
    for f in ("waypoints_m", "served_node", "p_target_frac", "rt_db", "sigma_frac", "phi_per_db"):
        assert np.array_equal(getattr(mine, f), getattr(theirs, f)), f
    assert (mine.mode, mine.d_max_m) == (theirs.mode, theirs.d_max_m)
    ref_mine = reference_plan(problem)
    ref_theirs = bridge.reference_plan(mission, world)
    assert np.array_equal(ref_mine.waypoints_m, ref_theirs.waypoints_m)
    assert np.array_equal(ref_mine.served_node, ref_theirs.served_node)
    batch = fly_tours([world], [mine], [np.random.default_rng(2)])
    rep = reports(batch, [[n.req_bits for n in world.nodes]], [4])[0]
    assert rep == bridge.report_from_outcome(batch.lane(0), mission, 4, world=world)
