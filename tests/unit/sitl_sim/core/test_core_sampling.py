"""erf / Φ / Φ⁻¹ against the stdlib, and truncated-normal moments against the closed form."""

from __future__ import annotations

import math
import statistics

import numpy as np

from sitl_sim.core.sampling import erf, erfc, norm_cdf, norm_ppf, truncated_normal


def test_erf_matches_math_erf() -> None:
    x = np.linspace(-8.0, 8.0, 20001)
    ref = np.array([math.erf(v) for v in x])
    assert np.max(np.abs(erf(x) - ref)) < 2e-15


def test_erfc_is_relatively_accurate_in_the_tail() -> None:
    x = np.linspace(-3.0, 25.0, 20001)
    ref = np.array([math.erfc(v) for v in x])
    assert np.max(np.abs(erfc(x) - ref) / ref) < 2e-13
    assert erfc(np.array([30.0]))[0] == 0.0


def test_cdf_and_ppf_roundtrip_against_statistics() -> None:
    nd = statistics.NormalDist()
    p = np.concatenate([np.linspace(1e-6, 1 - 1e-6, 5001), np.logspace(-250, -2, 200)])
    ref = np.array([nd.inv_cdf(v) for v in p])
    np.testing.assert_allclose(norm_ppf(p), ref, rtol=1e-12, atol=1e-13)
    x = np.linspace(-30.0, 5.0, 3001)
    ref_cdf = [0.5 * math.erfc(-v / math.sqrt(2.0)) for v in x]
    np.testing.assert_allclose(norm_cdf(x), ref_cdf, rtol=1e-12, atol=0)
    assert norm_ppf(np.array([0.0]))[0] == -np.inf and norm_ppf(np.array([1.0]))[0] == np.inf


def _truncnorm_moments(mu: float, sigma: float) -> tuple[float, float]:
    """Closed form on [0, 1]: Z = Φ(β) − Φ(α), mean = μ + σ(φ(α) − φ(β))/Z,
    var = σ²[1 + (αφ(α) − βφ(β))/Z − ((φ(α) − φ(β))/Z)²]."""
    nd = statistics.NormalDist()
    a, b = (0.0 - mu) / sigma, (1.0 - mu) / sigma
    z = nd.cdf(b) - nd.cdf(a)
    pa, pb = nd.pdf(a), nd.pdf(b)
    mean = mu + sigma * (pa - pb) / z
    var = sigma**2 * (1.0 + (a * pa - b * pb) / z - ((pa - pb) / z) ** 2)
    return mean, var


def test_truncated_normal_moments() -> None:
    rng = np.random.default_rng(11)
    n = 200_000
    for mu, sigma in [(0.0, 0.2), (0.5, 0.2), (1.0, 0.2), (0.9, 0.05), (0.3, 1.0)]:
        u = truncated_normal(np.full(n, mu), np.full(n, sigma), 0.0, 1.0, rng.random(n))
        assert u.min() >= 0.0 and u.max() <= 1.0
        mean, var = _truncnorm_moments(mu, sigma)
        se = math.sqrt(var / n)
        assert abs(u.mean() - mean) < 5 * se, (mu, sigma)
        assert abs(u.var() - var) < 0.02 * var, (mu, sigma)


def test_truncated_normal_is_the_inverse_cdf_of_the_uniform() -> None:
    # U = 0.5 with μ = 0.5 lands on the median, 0.5; U = 0 and 1 land on the bounds.
    out = truncated_normal(np.full(3, 0.5), np.full(3, 0.2), 0.0, 1.0, np.array([0.5, 0.0, 1.0]))
    np.testing.assert_allclose(out, [0.5, 0.0, 1.0], atol=1e-15)
