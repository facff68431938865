"""Every policy's ∇ log π against central finite differences (check_policy), and golden values."""

from __future__ import annotations

import math

import numpy as np
import power_policy as power
import pytest

from ferry_gcs.learning.check import check_policy
from ferry_gcs.learning.learners import metalearner
from ferry_gcs.learning.policies import waypoint


def test_waypoint_gradient_matches_finite_differences() -> None:
    rng = np.random.default_rng(1)
    theta = rng.normal(0.0, 5.0, (3, 2))
    draw = waypoint.sample_waypoints(theta, 1.0, rng=rng)
    res = check_policy(
        lambda th: waypoint.log_prob(th, draw.u_m, 1.0),
        lambda th: waypoint.grad_log_prob(th, draw.u_m, 1.0),
        theta,
    )
    assert res.ok, res
    np.testing.assert_allclose(draw.grad_log_prob, draw.u_m - theta, rtol=1e-12)


def test_waypoint_sample_is_seeded_and_has_sigma() -> None:
    theta = np.zeros((2000, 2))
    a = waypoint.sample_waypoints(theta, 1.0, rng=np.random.default_rng(5))
    b = waypoint.sample_waypoints(theta, 1.0, rng=np.random.default_rng(5))
    assert np.array_equal(a.u_m, b.u_m)
    assert 0.95 < a.u_m.std() < 1.05  # σ_w = 1 over 4000 draws
    # σ_w = 0.5: eq. (9) scales the eligibility by 1/σ² = 4.
    c = waypoint.sample_waypoints(theta[:1], 0.5, rng=np.random.default_rng(2))
    np.testing.assert_allclose(c.grad_log_prob, 4.0 * c.u_m, rtol=1e-12)


def _eq14_as_printed(
    theta: np.ndarray, s: np.ndarray, u: np.ndarray, sigma: float, phi: float
) -> np.ndarray:
    """Eq. (14) typed in literally from the paper, written independently of power.py."""
    p_t, r_t = theta
    ex = np.exp(phi * (r_t - s))
    d_p = (u - p_t / (1 + ex)) / (sigma**2 * (1 + ex))
    d_r = -(p_t * phi * ex * (u - p_t / (1 + ex))) / (sigma**2 * (1 + ex) ** 2)
    return np.stack([d_p, d_r], axis=-1)


@pytest.mark.parametrize("theta", [[1.0, -30.0], [0.6, 3.0], [0.3, 12.0]])
def test_power_gradient_is_eq14_and_matches_finite_differences(theta: list[float]) -> None:
    rng = np.random.default_rng(2)
    th = np.array(theta)
    s_db = np.linspace(-15.0, 15.0, 25)
    u = power.sample_power_frac(th, s_db, 0.2, 1.0, rng=rng)
    np.testing.assert_allclose(
        power.grad_log_prob(th, s_db, u, 0.2, 1.0),
        _eq14_as_printed(th, s_db, u, 0.2, 1.0),
        rtol=1e-12,
        atol=1e-300,
    )
    res = check_policy(
        lambda t: power.log_prob(t, s_db, u, 0.2, 1.0),
        lambda t: power.eligibility(t, s_db, u, 0.2, 1.0),
        th,
        rtol=1e-6,
    )
    assert res.ok, res


def test_power_mean_golden_values() -> None:
    # s = R_T: the sigmoid is ½, m = P_target/2; s = R_T + ln(3)/φ: e^{−ln 3} = ⅓, m = ¾ P_target.
    th = np.array([0.8, 2.0])
    m = power.mean_power_frac(th, np.array([2.0, 2.0 + math.log(3.0)]), 1.0)
    np.testing.assert_allclose(m, [0.4, 0.6], rtol=1e-12)
    # R_T = −inf (Half-power, Reference): m = P_target everywhere, no overflow.
    m_inf = power.mean_power_frac(np.array([0.5, -np.inf]), np.array([-100.0, 40.0]), 1.0)
    np.testing.assert_array_equal(m_inf, [0.5, 0.5])


def test_power_draws_stay_in_unit_interval() -> None:
    rng = np.random.default_rng(3)
    u = power.sample_power_frac(np.array([1.0, -30.0]), np.zeros(5000), 0.2, 1.0, rng=rng)
    assert u.min() >= 0.0 and u.max() <= 1.0
    # Mean of N(1, 0.2²) truncated to [0, 1]: 1 − 0.2·φ(0)/(Φ(0) − Φ(−5)) ≈ 1 − 0.2·0.7979
    # = 0.8404.
    assert abs(u.mean() - 0.8404) < 0.01


def test_check_policy_catches_a_wrong_gradient() -> None:
    rng = np.random.default_rng(4)
    th = np.array([0.6, 3.0])
    s_db = np.linspace(-5.0, 10.0, 10)
    u = power.sample_power_frac(th, s_db, 0.2, 1.0, rng=rng)
    wrong = check_policy(
        lambda t: power.log_prob(t, s_db, u, 0.2, 1.0),
        lambda t: -power.eligibility(t, s_db, u, 0.2, 1.0),
        th,
    )
    assert not wrong.ok


def test_metapolicy_gradient_uses_one_minus_tanh_squared() -> None:
    rng = np.random.default_rng(5)
    theta = rng.normal(0.0, 1.0, (2, 2))
    s_mu = 0.8
    u = metalearner.sample_meta_action(theta, s_mu, 0.2, 3, rng=rng)
    res = check_policy(
        lambda t: metalearner.meta_log_prob(t, s_mu, u, 0.2),
        lambda t: metalearner.meta_grad_log_prob(t, s_mu, u, 0.2),
        theta,
    )
    assert res.ok, res

    def printed(t: np.ndarray) -> np.ndarray:  # the paper's (1 − tanh)², eq. (19) as printed
        a = t[0] * s_mu + t[1]
        z = np.sum((u - np.tanh(a)) / 0.2**2 * (1 - np.tanh(a)) ** 2, axis=0)
        return np.stack([s_mu * z, z])

    assert not check_policy(lambda t: metalearner.meta_log_prob(t, s_mu, u, 0.2), printed, theta).ok


def test_metapolicy_gradient_golden_value() -> None:
    # Θ = 0, s = 0.5, u = [0.1, −0.2], σ = 0.2: tanh(0) = 0, 1 − 0 = 1, Z = u/0.04 = [2.5, −5];
    # ∇ = [[s·Z], [Z]] = [[1.25, −2.5], [2.5, −5]].
    g = metalearner.meta_grad_log_prob(np.zeros((2, 2)), 0.5, np.array([0.1, -0.2]), 0.2)
    np.testing.assert_allclose(g, [[1.25, -2.5], [2.5, -5.0]], rtol=1e-12)


@pytest.mark.parametrize("theta", [[0.0, -30.0], [0.15, -5.0], [0.6, 2.0]])
def test_truncated_power_gradient_matches_finite_differences(theta: list[float]) -> None:
    rng = np.random.default_rng(8)
    s_db = rng.uniform(-15.0, 20.0, 40)
    u = rng.uniform(0.0, 1.0, 40)
    th = np.array(theta)
    res = check_policy(
        lambda t: power.truncated_log_prob(t, s_db, u, 0.2, 1.0),
        lambda t: power.truncated_grad_log_prob(t, s_db, u, 0.2, 1.0).sum(axis=0),
        th,
    )
    assert res.ok, res


def test_printed_score_is_biased_near_zero_and_the_truncated_one_is_not() -> None:
    # R_T = −40 dB, s = 20 dB: sigmoid ≈ 1, so m = P_target and ∂/∂P_target = (u − m)/σ² (printed).
    # Golden value at m = 0 (half-normal): E[u] = σ·√(2/π), so E[(u − m)/σ²] = √(2/π)/σ
    # = 0.79788/0.2 = 3.989 per step; the truncated score's mean is 0 (a score has mean 0).
    n = 200_000
    rng = np.random.default_rng(3)
    s_db = np.full(n, 20.0)
    for p_target, printed_mean in [(0.0, math.sqrt(2.0 / math.pi) / 0.2), (0.5, 0.0)]:
        th = np.array([p_target, -40.0])
        u = power.sample_power_frac(th, s_db, 0.2, 1.0, rng=rng)
        printed = power.grad_log_prob(th, s_db, u, 0.2, 1.0)[:, 0]
        exact = power.truncated_grad_log_prob(th, s_db, u, 0.2, 1.0)[:, 0]
        se = printed.std() / math.sqrt(n)
        assert abs(printed.mean() - printed_mean) < 5 * se, p_target
        assert abs(exact.mean()) < 5 * se, p_target
