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
    truncated_normal_scores,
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


def _truncated_log_pdf_at(x: float, mean: float, sigma: float) -> float:
    # log p(x) of N(mean, σ) on [0, 1] from the stdlib (no code shared with sampling.py).
    nd = statistics.NormalDist(mean, sigma)
    return math.log(nd.pdf(x)) - math.log(nd.cdf(1.0) - nd.cdf(0.0))


def test_truncated_scores_are_the_derivatives_of_the_truncated_log_density() -> None:
    # σ·∂/∂mean and σ·∂/∂σ of log p(x) against central differences, near both bounds too.
    mean = np.array([0.0, 0.03, 0.1, 0.5, 0.9, 1.0, 0.2, 0.002])
    sigma = np.array([0.2, 0.2, 0.2, 0.2, 0.2, 0.2, 0.05, 0.004])
    x = np.array([0.05, 0.4, 0.0, 0.7, 1.0, 0.6, 0.22, 0.001])
    d_mean, d_sigma = truncated_normal_scores(mean, sigma, 0.0, 1.0, x)
    np.testing.assert_allclose(
        d_mean / sigma, truncated_normal_mean_score(mean, sigma, 0.0, 1.0, x), rtol=1e-12
    )
    for xi, m, s, dm, ds in zip(x, mean, sigma, d_mean, d_sigma, strict=True):
        h = 1e-6 * s
        fd_m = (_truncated_log_pdf_at(xi, m + h, s) - _truncated_log_pdf_at(xi, m - h, s)) / (2 * h)
        fd_s = (_truncated_log_pdf_at(xi, m, s + h) - _truncated_log_pdf_at(xi, m, s - h)) / (2 * h)
        np.testing.assert_allclose([dm / s, ds / s], [fd_m, fd_s], rtol=1e-6, atol=1e-6 / s)
    # Untruncated (eq. 14 as printed, extended to σ): t and t² − 1.
    t = (x - mean) / sigma
    printed = truncated_normal_scores(mean, sigma, 0.0, 1.0, x, truncated=False)
    np.testing.assert_allclose(printed[0], t, rtol=1e-15)
    np.testing.assert_allclose(printed[1], t * t - 1.0, rtol=1e-14, atol=1e-15)


def test_truncated_scores_have_zero_mean() -> None:
    # E[score] = 0 for both parameters (Monte Carlo, 200 000 draws per point, 5 standard errors),
    # where the truncation is felt at 0, at 1, at both, and not at all.
    rng = np.random.default_rng(12)
    n = 200_000
    for mu, sigma in [(0.0, 0.2), (1.0, 0.2), (0.5, 1.0), (0.5, 0.05), (0.0, 1e-3)]:
        m, s = np.full(n, mu), np.full(n, sigma)
        x = truncated_normal(m, s, 0.0, 1.0, rng.random(n))
        for score in truncated_normal_scores(m, s, 0.0, 1.0, x):
            assert abs(score.mean()) < 5 * score.std() / math.sqrt(n), (mu, sigma)
    # The printed σ-score t² − 1 does not: at m = 0 the half-normal's t² has mean 1 but the
    # mean-score t has mean √(2/π) (the bias the truncation term removes).
    x = truncated_normal(np.zeros(n), np.full(n, 0.2), 0.0, 1.0, rng.random(n))
    t_mean, _ = truncated_normal_scores(np.zeros(n), np.full(n, 0.2), 0.0, 1.0, x, truncated=False)
    assert abs(t_mean.mean() - math.sqrt(2.0 / math.pi)) < 0.01


def test_truncated_scores_stay_finite_for_a_vanishing_sigma() -> None:
    # Under RadioSpec.sigmoid_noise the std is σ·g with g down to e^−700: bounds of ~1e305.
    mean, sigma = np.array([3e-305, 0.0]), np.array([2e-305, 1e-300])
    x = truncated_normal(mean, sigma, 0.0, 1.0, np.array([0.3, 0.9]))
    assert np.all((x >= 0.0) & (x < 1e-290))
    d_mean, d_sigma = truncated_normal_scores(mean, sigma, 0.0, 1.0, x)
    assert np.all(np.isfinite(d_mean)) and np.all(np.isfinite(d_sigma))
