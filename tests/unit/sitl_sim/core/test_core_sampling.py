"""erf / Φ / Φ⁻¹ against the stdlib, and truncated-normal moments against the closed form."""

from __future__ import annotations

import math
import statistics

import numpy as np

from sitl_sim.core.sampling import (
    erf,
    erfc,
    norm_cdf,
    norm_ppf,
    truncated_normal,
    truncated_normal_mean_score,
)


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


def _truncated_log_pdf(x: float, mean: float, sigma: float) -> float:
    nd = statistics.NormalDist(mean, sigma)
    return math.log(nd.pdf(x) / (nd.cdf(1.0) - nd.cdf(0.0)))


def test_truncated_score_is_the_derivative_of_the_truncated_log_density() -> None:
    # Central differences of log p(x; mean) for N(mean, σ) truncated to [0, 1].
    mean = np.array([0.0, 0.03, 0.1, 0.5, 0.9, 1.0, 0.2])
    sigma = np.array([0.2, 0.2, 0.2, 0.2, 0.2, 0.2, 0.05])
    x = np.array([0.05, 0.4, 0.0, 0.7, 1.0, 0.6, 0.22])
    h = 1e-6
    fd = [
        (_truncated_log_pdf(xi, m + h, s) - _truncated_log_pdf(xi, m - h, s)) / (2 * h)
        for xi, m, s in zip(x, mean, sigma, strict=True)
    ]
    np.testing.assert_allclose(
        truncated_normal_mean_score(mean, sigma, 0.0, 1.0, x), fd, rtol=1e-6, atol=1e-6
    )


def test_truncated_score_has_zero_mean_where_eq14_as_printed_does_not() -> None:
    # E[score] = 0 for any density; (x − m)/σ² alone has mean +4.0 at m = 0, σ = 0.2
    # (docs/MODEL.md "Eligibility").
    rng = np.random.default_rng(11)
    n = 200_000
    mean, sigma = np.zeros(n), np.full(n, 0.2)
    x = truncated_normal(mean, sigma, 0.0, 1.0, rng.random(n))
    exact = truncated_normal_mean_score(mean, sigma, 0.0, 1.0, x)
    assert abs(exact.mean()) < 0.02
    assert abs(((x - mean) / sigma**2).mean() - 4.0) < 0.05  # √(2/π)/σ = 3.99
