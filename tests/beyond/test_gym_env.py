"""The Gymnasium env: registration, spaces, seeding, eq. (7) reward, truncation, check_env, and a
stock optimiser (CMA-ES from ``cma``) beating Reference through it."""

from __future__ import annotations

import math
import subprocess
import sys
import warnings

import cma
import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from gymnasium.wrappers import RescaleAction

from ferry_gcs.experiments.gym_env import ENV_ID, DataFerryEnv


def _check(env: DataFerryEnv) -> None:
    with warnings.catch_warnings():
        # Any other warning of the checker fails the test. The two advisory ones are by design:
        # physical units (not [-1, 1]) in the action, unbounded ratios in the observation.
        warnings.simplefilter("error")
        warnings.filterwarnings("ignore", message=".*symmetric and normalized")
        warnings.filterwarnings("ignore", message=".*maximum value is infinity")
        check_env(env, skip_render_check=True)


def test_registered_and_checked_single_node() -> None:
    env = gymnasium.make(ENV_ID, preset="single-node", n_tours=3)
    assert isinstance(env.unwrapped, DataFerryEnv)
    _check(env.unwrapped)


def test_module_prefixed_id_needs_no_import() -> None:
    env = gymnasium.make("ferry_gcs.experiments.gym_env:ferry/DataFerry-v0", preset="five-node")
    assert env.unwrapped.preset == "five-node" and env.action_space.shape == (20,)


def test_importing_ferry_gcs_registers_the_env_in_a_bare_interpreter() -> None:
    # A fresh interpreter: nothing of ferry imported before gymnasium.make resolves the id.
    code = (
        "import sys, gymnasium\n"
        "env = gymnasium.make('ferry_gcs:ferry/DataFerry-v0', n_tours=2)\n"
        "assert 'ferry_gcs.experiments.gym_env' in sys.modules\n"
        "print(type(env.unwrapped).__name__, env.action_space.shape)\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=True
    ).stdout
    assert out == "DataFerryEnv (4,)\n"
    code = (
        "import sys, gymnasium, ferry_gcs\n"
        "print('ferry/DataFerry-v0' in gymnasium.registry, "
        "'ferry_gcs.experiments.gym_env' in sys.modules)\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=True
    ).stdout
    assert out == "True False\n"  # registered, and the env module (sitl_sim) not loaded yet


def test_relative_reward_scores_the_reference_tour_minus_one() -> None:
    kw: dict = {"preset": "single-node", "waypoint_sigma_m": 0.0, "power_sigma_frac": 0.0}
    for reward in ("relative", "eq7"):
        env = DataFerryEnv(reward=reward, **kw)
        _, info = env.reset(seed=4)
        _, r, *_ = env.step(env.reference_action)
        e_ref = info["reference_energy_j"]
        want = -1.0 if reward == "relative" else -e_ref
        assert r == pytest.approx(want, rel=1e-6), reward
    env = DataFerryEnv(reward="relative", preset="single-node")
    env.reset(seed=0)
    env.action_space.seed(0)
    rewards = [env.step(env.action_space.sample())[1] for _ in range(30)]
    assert -1000.0 < min(rewards) and max(rewards) < 0.0  # eq. 7 gives ≈ -1e7 here
    with pytest.raises(ValueError, match="unknown reward"):
        DataFerryEnv(reward="log")


@pytest.mark.slow
def test_checked_five_node() -> None:
    _check(DataFerryEnv("five-node", n_tours=3))


def test_spaces_layout() -> None:
    env = DataFerryEnv("five-node")
    # Action: 5 waypoint offsets (±10 m), 5 P_target [0, 1], 5 R_T [-40, 40] dB.
    assert env.action_space.shape == (20,)
    np.testing.assert_array_equal(env.action_space.low, [-10] * 10 + [0] * 5 + [-40] * 5)
    np.testing.assert_array_equal(env.action_space.high, [10] * 10 + [1] * 5 + [40] * 5)
    # Observation: d/d_max, 5 energy ratios, then the 20 parameters.
    assert env.observation_space.shape == (26,)
    assert np.all(env.observation_space.low[:6] == 0)
    assert np.all(np.isinf(env.observation_space.high[:6]))


def test_reset_observes_the_reference_tour_and_seeds_the_problem() -> None:
    env = DataFerryEnv("single-node")
    obs, info = env.reset(seed=3)
    # d_max = 2 × Reference length, so d/d_max = 0.5; energy ratio 1; P_target 1, R_T -40.
    np.testing.assert_array_equal(obs, np.array([0.5, 1.0, 0.0, 0.0, 1.0, -40.0], np.float32))
    assert info["d_max_m"] == pytest.approx(2.0 * info["length_m"])
    assert info["energy_ratio"] == 1.0 and 3000.0 < info["reference_energy_j"] < 9000.0
    node = env.problem.world.nodes[0].position_m
    env.reset(seed=3)
    assert env.problem.world.nodes[0].position_m == node
    env.reset(seed=4)
    assert env.problem.world.nodes[0].position_m != node
    env.reset()  # no seed: the next problem from the same generator
    assert env.problem.world.nodes[0].position_m != node


def test_step_reward_is_eq7_and_episode_truncates() -> None:
    env = DataFerryEnv("single-node", n_tours=3)
    env.reset(seed=5)
    truncated = []
    for _ in range(3):
        obs, r, terminated, trunc, info = env.step(env.reference_action)
        overrun_m = max(0.0, info["length_m"] - info["d_max_m"])
        assert r == pytest.approx(-(overrun_m**3 + info["energy_j"]), rel=1e-12)
        assert obs[0] == pytest.approx(info["length_m"] / info["d_max_m"], rel=1e-6)
        assert obs[1] == pytest.approx(info["energy_ratio"], rel=1e-6)
        assert not terminated
        truncated.append(trunc)
    assert truncated == [False, False, True]


def test_noise_is_on_by_default_and_off_on_request() -> None:
    def two_rewards(env: DataFerryEnv) -> list[float]:
        env.reset(seed=8)
        action = env.reference_action.copy()
        action[3] = 0.0  # R_T = 0 dB: the power draws matter
        return [env.step(action)[1] for _ in range(2)]

    noisy = two_rewards(DataFerryEnv("single-node"))
    assert noisy[0] != noisy[1]
    quiet = two_rewards(DataFerryEnv("single-node", waypoint_sigma_m=0.0, power_sigma_frac=0.0))
    assert quiet[0] == quiet[1]


def test_actions_outside_the_box_are_clipped() -> None:
    env = DataFerryEnv("single-node", waypoint_sigma_m=0.0, power_sigma_frac=0.0)
    env.reset(seed=2)
    inside = env.step(np.array([10.0, -10.0, 1.0, 40.0], np.float32))
    env.reset(seed=2)
    outside = env.step(np.array([50.0, -90.0, 7.0, 400.0], np.float32))
    assert inside[1] == outside[1]
    np.testing.assert_array_equal(outside[0][2:], [10.0, -10.0, 1.0, 40.0])


def test_rescale_wrapper_for_normalised_agents() -> None:
    env = RescaleAction(DataFerryEnv("single-node", n_tours=1), np.float32(-1.0), np.float32(1.0))
    env.reset(seed=1)
    obs, *_ = env.step(np.array([0.0, 0.0, 1.0, -1.0], np.float32))
    # -1..1 maps to the box: 0 → 0 m offset, 1 → P_target 1, -1 → R_T -40 dB.
    np.testing.assert_array_equal(obs[2:], [0.0, 0.0, 1.0, -40.0])


def test_bad_arguments() -> None:
    with pytest.raises(ValueError, match="preset"):
        DataFerryEnv("three-node")
    with pytest.raises(ValueError, match="n_tours"):
        DataFerryEnv(n_tours=0)
    with pytest.raises(RuntimeError, match="reset"):
        DataFerryEnv().step(np.zeros(4, np.float32))


def _cma(env: gymnasium.Env, *, seed: int, generations: int) -> cma.CMAEvolutionStrategy:
    """Stock CMA-ES (``cma``) driven only through ``step``, in the box normalised to [0, 1],
    popsize 6, σ0 = 0.15, started at the Reference-like action."""
    lo, hi = env.action_space.low.astype(float), env.action_space.high.astype(float)
    rng = np.random.default_rng(seed)
    z0 = (env.unwrapped.reference_action - lo) / (hi - lo)
    es = cma.CMAEvolutionStrategy(
        z0,
        0.15,
        {
            "bounds": [0.0, 1.0],
            "popsize": 6,
            "seed": math.nan,
            "verbose": -9,
            "verb_log": 0,
            "verb_disp": 0,
            "randn": lambda lam, n: rng.standard_normal((lam, n)),
        },
    )
    for _ in range(generations):
        zs = es.ask()
        es.tell(zs, [-env.step(lo + np.asarray(z) * (hi - lo))[1] for z in zs])
    return es


def _action(env: gymnasium.Env, z: np.ndarray) -> np.ndarray:
    lo, hi = env.action_space.low.astype(float), env.action_space.high.astype(float)
    # float64, exactly what the optimiser flew (the env computes in float64 either way).
    return lo + np.clip(z, 0.0, 1.0) * (hi - lo)


def test_stock_cmaes_beats_reference_noise_off() -> None:
    # Noise off, so a tour's reward is a function of the action: 5 generations (30 tours) on
    # problem seed 2. The best candidate flown again gives the same reward and beats the
    # Reference-like action by ≥ 20 % (measured: 0.68 of its cost; seeds 1-8 give 0.57-0.86).
    env = gymnasium.make(
        ENV_ID, preset="single-node", n_tours=100, waypoint_sigma_m=0.0, power_sigma_frac=0.0
    )
    env.reset(seed=2)
    es = _cma(env, seed=2, generations=5)
    r_best = env.step(_action(env, es.result.xbest))[1]
    r_ref = env.step(env.unwrapped.reference_action)[1]
    assert r_best == -es.result.fbest
    assert r_ref < -0.9 * env.unwrapped.info.reference_energy_j
    assert r_best > 0.8 * r_ref  # rewards are negative: a smaller cost


@pytest.mark.slow
def test_stock_cmaes_beats_reference_with_the_papers_noise() -> None:
    # The default (stochastic) env, problem seed 3, 8 generations (48 tours); then the final
    # search mean and the Reference-like action fly 8 tours each on the same problem.
    env = gymnasium.make(ENV_ID, preset="single-node", n_tours=1000)
    env.reset(seed=3)
    es = _cma(env, seed=3, generations=8)
    best = _action(env, es.result.xfavorite)

    def mean_reward(action: np.ndarray) -> tuple[float, float]:
        steps = [env.step(action) for _ in range(8)]
        return (
            float(np.mean([s[1] for s in steps])),
            float(np.mean([s[4]["energy_ratio"] for s in steps])),
        )

    r_cma, e_cma = mean_reward(best)
    r_ref, e_ref = mean_reward(env.unwrapped.reference_action)
    # Reference-like flies ≈ 1.0 of the Reference energy; CMA-ES saves ≥ 15 % of it, in reward
    # (eq. 7, overrun included) as well as in energy.
    assert e_ref > 0.9
    assert r_cma > 0.85 * r_ref
    assert e_cma < 0.85 * e_ref
