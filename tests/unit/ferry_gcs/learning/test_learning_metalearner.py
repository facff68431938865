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
    assert np.array_equal(gpomdp_gradient(np.zeros((0, 2, 2)), np.zeros(0), gamma=0.25, window=2),
                          np.zeros((2, 2)))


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
