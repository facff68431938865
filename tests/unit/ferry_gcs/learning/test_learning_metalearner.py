"""G(PO)MDP with sliding windows against a brute-force sum; eq. (22)'s zero crossings."""

from __future__ import annotations

import numpy as np
import pytest

from ferry_gcs.learning.learners import metalearner
from ferry_gcs.learning.learners.metalearner import (
    TRANSFER_THETA,
    gpomdp_gradient,
    metapolicy_mean,
    scale_to_length,
)


def _brute_force(grads: np.ndarray, r: np.ndarray, gamma: float, n: int) -> np.ndarray:
    """Eq. (21) with Peters & Schaal's per-step optimal baseline, by explicit loops.

    One window starts at every step j and holds steps j..min(j+n, L−1); p is the offset in it.
    """
    big_l, n_par = grads.shape
    windows = [list(range(j, min(j + n, big_l - 1) + 1)) for j in range(big_l)]
    out = np.zeros(n_par)
    for h in range(n_par):
        # Per offset p: b_p = Σ_windows (Σ_{k≤p} ∇)² γ^p r_p / Σ_windows (Σ_{k≤p} ∇)².
        num: dict[int, float] = {}
        den: dict[int, float] = {}
        for w in windows:
            for p in range(len(w)):
                c = sum(grads[w[k], h] for k in range(p + 1))
                num[p] = num.get(p, 0.0) + c * c * gamma**p * r[w[p]]
                den[p] = den.get(p, 0.0) + c * c
        base = {p: (num[p] / den[p] if den[p] > 0 else 0.0) for p in num}
        total = 0.0
        for w in windows:
            for p in range(len(w)):
                c = sum(grads[w[k], h] for k in range(p + 1))
                total += c * (gamma**p * r[w[p]] - base[p])
        out[h] = total / len(windows)
    return out


@pytest.mark.parametrize("length", [1, 2, 3, 7, 25])
def test_gpomdp_matches_brute_force(length: int) -> None:
    rng = np.random.default_rng(length)
    grads = rng.normal(0.0, 2.0, (length, 2, 2))
    r = rng.normal(0.0, 500.0, length)
    got = gpomdp_gradient(grads, r, gamma=0.25, window=2)
    want = _brute_force(grads.reshape(length, 4), r, 0.25, 2).reshape(2, 2)
    np.testing.assert_allclose(got, want, rtol=1e-10, atol=1e-9)


def test_gpomdp_hand_value_two_steps() -> None:
    # L = 2, one parameter, n = 2, γ = 0.25: grads [1, 2], r_μ [4, 8].
    # Window 0 = steps (0, 1): p=0: c=1, credit 4;  p=1: c=3, credit 0.25·8 = 2.
    # Window 1 = step (1):     p=0: c=2, credit 8.
    # b_0 = (1·4 + 4·8)/(1 + 4) = 36/5 = 7.2;  b_1 = (9·2)/9 = 2.
    # ĝ = ½[1·(4 − 7.2) + 3·(2 − 2) + 2·(8 − 7.2)] = ½[−3.2 + 0 + 1.6] = −0.8.
    g = gpomdp_gradient(np.array([[1.0], [2.0]]), np.array([4.0, 8.0]), gamma=0.25, window=2)
    np.testing.assert_allclose(g, [-0.8], rtol=1e-12)


def test_gpomdp_empty_trajectory_is_zero() -> None:
    assert np.array_equal(
        gpomdp_gradient(np.zeros((0, 2, 2)), np.zeros(0), gamma=0.25, window=2), np.zeros((2, 2))
    )


def test_eq22_zero_crossings() -> None:
    # ΔP_target = tanh(1.70 s − 1.61) = 0 at s = 1.61/1.70 = 0.94706;
    # ΔR_T = tanh(−1.16 s + 1.34) = 0 at s = 1.34/1.16 = 1.15517.
    s_p, s_r = 1.61 / 1.70, 1.34 / 1.16
    assert s_p == pytest.approx(0.947, abs=5e-4) and s_r == pytest.approx(1.155, abs=5e-4)
    np.testing.assert_allclose(metapolicy_mean(TRANSFER_THETA, s_p)[0], 0.0, atol=1e-12)
    np.testing.assert_allclose(metapolicy_mean(TRANSFER_THETA, s_r)[1], 0.0, atol=1e-12)
    # Short tours (s < 0.947) lower P_target and raise R_T: both save energy.
    low = metapolicy_mean(TRANSFER_THETA, 0.5)
    assert low[0] < 0 < low[1]
    # Overlong tours (s > 1.155) raise P_target and lower R_T.
    high = metapolicy_mean(TRANSFER_THETA, 1.3)
    assert high[0] > 0 > high[1]


def test_scale_to_length_per_row() -> None:
    out = scale_to_length(np.array([[3.0, 4.0], [0.0, 0.0], [0.0, -2.0]]), 0.3)
    np.testing.assert_allclose(out, [[0.18, 0.24], [0.0, 0.0], [0.0, -0.3]], rtol=1e-12)


def test_meta_draws_are_seeded() -> None:
    a = metalearner.sample_meta_action(TRANSFER_THETA, 0.7, 0.2, 3, rng=np.random.default_rng(9))
    b = metalearner.sample_meta_action(TRANSFER_THETA, 0.7, 0.2, 3, rng=np.random.default_rng(9))
    assert a.shape == (3, 2) and np.array_equal(a, b)


def test_fisher_matches_sampled_score_outer_products() -> None:
    # F_i = E[∇_{Θ_i} log π_μ ∇_{Θ_i} log π_μᵀ] per column, averaged over the states, with the
    # joint score of 3 nodes' independent draws (eq. 18-19 summed over nodes).
    theta = np.array([[0.8, -0.5], [-0.6, 0.9]])
    states = np.array([0.55, 0.8, 1.0, 1.25])
    rng = np.random.default_rng(11)
    brute = np.zeros((2, 2, 2))
    draws = 20000
    for s in states:
        u = metalearner.metapolicy_mean(theta, s) + 0.2 * rng.standard_normal((draws, 3, 2))
        mean = metalearner.metapolicy_mean(theta, s)
        z = np.sum((u - mean) / 0.2**2 * (1.0 - mean**2), axis=1)  # (draws, 2) per column
        score = np.stack([s * z, z], axis=1)  # (draws, [weight, bias], column)
        brute += np.einsum("dji,dki->ijk", score, score) / draws
    brute /= len(states)
    # The same score as meta_grad_log_prob, checked on one draw.
    u0 = metalearner.sample_meta_action(theta, 0.8, 0.2, 3, rng=rng)
    mean0 = metalearner.metapolicy_mean(theta, 0.8)
    z0 = np.sum((u0 - mean0) / 0.04 * (1.0 - mean0**2), axis=0)
    np.testing.assert_allclose(
        metalearner.meta_grad_log_prob(theta, 0.8, u0, 0.2), [0.8 * z0, z0], rtol=1e-12
    )
    got = metalearner.fisher_information(theta, states, 0.2, np.full(len(states), 3))
    np.testing.assert_allclose(got, brute, rtol=0.03)
    assert got.shape == (2, 2, 2) and np.all(got[:, 0, 1] > 0)  # x = [s, 1] not centred


def test_natural_gradient_solves_each_column_with_a_relative_ridge() -> None:
    fisher = np.array([[[2.0, 1.0], [1.0, 1.0]], [[0.0, 0.0], [0.0, 0.0]]])
    g = np.array([[1.0, 5.0], [0.0, -3.0]])
    got = metalearner.natural_gradient(g, fisher, ridge=0.0)
    np.testing.assert_allclose(got[:, 0], np.linalg.solve(fisher[0], g[:, 0]), rtol=1e-12)
    np.testing.assert_array_equal(got[:, 1], [0.0, 0.0])  # saturated column: no step
    # λ = ridge × mean diagonal (1.5 here): scale-free, the same direction for 10·F.
    ridged = metalearner.natural_gradient(g, fisher, ridge=0.1)
    np.testing.assert_allclose(
        ridged[:, 0], np.linalg.solve(fisher[0] + 0.15 * np.eye(2), g[:, 0]), rtol=1e-12
    )
    np.testing.assert_allclose(
        metalearner.natural_gradient(g, 10 * fisher, ridge=0.1), ridged / 10, rtol=1e-12
    )


def test_meta_update_rules_step_alpha_and_refuse_unknown() -> None:
    theta, g = np.zeros((2, 2)), np.array([[3.0, 0.0], [4.0, 0.0]])
    s = np.array([0.6, 0.9, 1.2])
    kw = dict(step=0.3, s_mu=s, n_actions=np.ones(3), sigma=0.2, ridge=0.01)
    plain = metalearner.meta_update(theta, g, rule="plain", **kw)
    np.testing.assert_allclose(plain, [[0.18, 0.0], [0.24, 0.0]], rtol=1e-12)
    natural = metalearner.meta_update(theta, g, rule="natural", **kw)
    assert np.linalg.norm(natural - theta) == pytest.approx(0.3, rel=1e-12)
    f = metalearner.fisher_information(theta, s, 0.2)[0]
    want = np.linalg.solve(f + 0.01 * np.trace(f) / 2 * np.eye(2), g[:, 0])
    np.testing.assert_allclose(natural[:, 0], 0.3 * want / np.linalg.norm(want), rtol=1e-12)
    np.testing.assert_array_equal(
        metalearner.meta_update(theta, np.zeros((2, 2)), rule="natural", **kw), theta
    )
    with pytest.raises(ValueError, match="unknown metapolicy step rule"):
        metalearner.meta_update(theta, g, rule="newton", **kw)


def _synthetic_mu_problem(rule: str, *, seed: int, runs: int = 40) -> list[float]:
    """A μ-bandit with a known optimum: states s_μ ~ U[0.5, 1.3] (not centred, as the lab's),
    reward −|u_μ − tanh(Θ*·[s, 1])|², so E[r] is maximal at Θ = Θ* = eq. (22). Each run is 400
    μ-steps, G(PO)MDP without credit to later steps (window 0). Returns |Θ − Θ*| after each run.
    """
    rng = np.random.default_rng(seed)
    theta, dist = np.zeros((2, 2)), []
    for _ in range(runs):
        s = rng.uniform(0.5, 1.3, 400)
        grads, rewards = [], []
        for sk in s:
            u = metalearner.sample_meta_action(theta, sk, 0.2, 1, rng=rng)
            rewards.append(-np.sum((u[0] - metapolicy_mean(TRANSFER_THETA, sk)) ** 2))
            grads.append(metalearner.meta_grad_log_prob(theta, sk, u, 0.2))
        g = gpomdp_gradient(np.array(grads), np.array(rewards), gamma=0.25, window=0)
        theta = metalearner.meta_update(
            theta, g, rule=rule, step=0.3, s_mu=s, n_actions=np.ones(len(s)), sigma=0.2, ridge=0.01
        )
        dist.append(float(np.linalg.norm(theta - TRANSFER_THETA)))
    return dist


@pytest.mark.parametrize("seed", [0, 1])
def test_natural_step_converges_where_the_plain_one_does_not(seed: int) -> None:
    # |Θ* − 0| = 2.95. The natural step reaches Θ* within ~10 runs and then stays within about
    # one α_μ = 0.3 of it; the plain step crosses the weight/bias valley instead of running
    # along it and is still ≥ 0.85 away after 40 runs (measured 0.91-0.97 over seeds 0-3).
    natural = _synthetic_mu_problem("natural", seed=seed)
    plain = _synthetic_mu_problem("plain", seed=seed)
    assert max(natural[19:]) < 0.4
    assert min(plain) > 0.85


def test_row_norms_are_numpys_norms_bit_for_bit() -> None:
    # row_norms replaces np.linalg.norm(axis=1) on the per-trial path: results must not move.
    rng = np.random.default_rng(11)
    for shape in [(1, 2), (5, 2), (3, 7)]:
        a = rng.standard_normal(shape) * 10.0 ** rng.integers(-8, 8, shape)
        a[0] = 0.0
        got = metalearner.row_norms(a)
        assert got.shape == (shape[0], 1)
        assert np.array_equal(got, np.linalg.norm(a, axis=1, keepdims=True))
    assert metalearner.row_norms(np.zeros((2, 2)))[:, 0].tolist() == [0.0, 0.0]
