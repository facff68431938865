"""Vectorised normal CDF, its inverse, and inverse-CDF truncated-normal sampling (eq. 13).

numpy has no ``erf``. We build ``erfc`` at import time from the scaled function
``erfcx(x) = exp(x²)·erfc(x)``, which is smooth on [0, ∞): ``[0, 26]`` is split into
``ERFCX_PIECES`` = 416 intervals of width 1/16, each interpolated by a degree-7 polynomial at
Chebyshev nodes from the stdlib's ``math.erfc``
(accurate to ~1 ulp) and stored as power-basis coefficients in the interval's local variable
``t`` in [-1, 1]. ``erfc = erfcx·exp(-x²)`` is then accurate RELATIVE to its value (< 1e-14, the
tests check it against ``math.erfc``), so Φ is accurate in its lower tail too. Beyond 26 erfc
underflows (< 6e-296) and is taken as 0.

The inverse normal CDF starts from Acklam's rational approximation (relative error 1.15e-9) and
takes one Halley step on that accurate lower-tail CDF (upper half by symmetry: ``1 - p`` is exact
for p >= 0.5), which brings it to ~1e-15 relative.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

__all__ = [
    "ACKLAM_A",
    "ACKLAM_B",
    "ACKLAM_C",
    "ACKLAM_D",
    "BOUND_CLIP",
    "ERFCX_COEF_T",
    "ERFCX_PIECES",
    "ERFCX_WIDTH",
    "ERFCX_X_MAX",
    "PPF_P_LOW",
    "erf",
    "erfc",
    "norm_cdf",
    "norm_ppf",
    "truncated_normal",
    "truncated_normal_mean_score",
    "truncated_normal_scores",
]
# The tables and coefficients are public: the compiled kernel (compiled.py) evaluates the same.

FloatArray = npt.NDArray[np.float64]

ERFCX_X_MAX = 26.0
ERFCX_PIECES = 416
ERFCX_WIDTH = ERFCX_X_MAX / ERFCX_PIECES
_DEGREE = 7


def _erfcx_table() -> FloatArray:
    """Power-basis coefficients (pieces, degree+1), highest power first, for Horner's rule."""
    k = np.arange(_DEGREE + 1)
    nodes_t = np.cos(np.pi * (k + 0.5) / (_DEGREE + 1))
    rows = []
    for i in range(ERFCX_PIECES):
        centre = (i + 0.5) * ERFCX_WIDTH
        xs = [centre + 0.5 * ERFCX_WIDTH * t for t in nodes_t]
        values = [math.erfc(v) * math.exp(v * v) for v in xs]
        cheb = np.polynomial.chebyshev.chebfit(nodes_t, values, _DEGREE)
        rows.append(np.polynomial.chebyshev.cheb2poly(cheb)[::-1])
    return np.asarray(rows)


_ERFCX_COEF = _erfcx_table()
ERFCX_COEF_T = np.ascontiguousarray(_ERFCX_COEF.T)
"""(degree+1, pieces): one row per power, so a gather gives each power's coefficients in a row."""

# Acklam's inverse-normal coefficients (central region a/b, tails c/d).
ACKLAM_A = (
    -3.969683028665376e01,
    2.209460984245205e02,
    -2.759285104469687e02,
    1.383577518672690e02,
    -3.066479806614716e01,
    2.506628277459239e00,
)
ACKLAM_B = (
    -5.447609879822406e01,
    1.615858368580409e02,
    -1.556989798598866e02,
    6.680131188771972e01,
    -1.328068155288572e01,
)
ACKLAM_C = (
    -7.784894002430293e-03,
    -3.223964580411365e-01,
    -2.400758277161838e00,
    -2.549732539343734e00,
    4.374664141464968e00,
    2.938163982698783e00,
)
ACKLAM_D = (
    7.784695709041462e-03,
    3.224671290700398e-01,
    2.445134137142996e00,
    3.754408661907416e00,
)
PPF_P_LOW = 0.02425
BOUND_CLIP = 40.0
"""|α|, |β| of a truncated normal are clipped here (`_bounds_cdf`): Φ is exactly 0/1 beyond."""


def _erfc_nonneg(ax: FloatArray) -> FloatArray:
    """erfc for ax >= 0 via the erfcx table (relative error < 1e-14)."""
    scaled = ax * (1.0 / ERFCX_WIDTH)
    idx = np.minimum(scaled.astype(np.intp), ERFCX_PIECES - 1)
    # Local variable t = 2·(x − centre)/width, computed as 2·(x/width − idx) − 1.
    t = scaled - idx
    t *= 2.0
    t -= 1.0
    coef = ERFCX_COEF_T[:, idx]
    acc = coef[0] * t
    acc += coef[1]
    for j in range(2, _DEGREE + 1):
        acc *= t
        acc += coef[j]
    # exp(-x²) underflows harmlessly to 0 beyond the table; keep the argument bounded anyway.
    acc *= np.exp(-np.square(np.minimum(ax, ERFCX_X_MAX)))
    return np.where(ax < ERFCX_X_MAX, acc, 0.0)


def erfc(x: npt.ArrayLike) -> FloatArray:
    """Complementary error function, elementwise; relative error < 1e-14 for x >= 0.

    Parameters
    ----------
    x : array_like
        Argument [-].

    Returns
    -------
    ndarray
        erfc(x), same shape as ``x``; erfc(-x) = 2 - erfc(x).
    """
    x = np.asarray(x, dtype=np.float64)
    c = _erfc_nonneg(np.abs(x))
    return np.where(x < 0.0, 2.0 - c, c)


def erf(x: npt.ArrayLike) -> FloatArray:
    """Error function, elementwise, absolute error < 2e-15 (erf = ±(1 − erfc(|x|)))."""
    x = np.asarray(x, dtype=np.float64)
    out: FloatArray = np.copysign(1.0 - _erfc_nonneg(np.abs(x)), x)
    return out


def norm_cdf(x: npt.ArrayLike) -> FloatArray:
    """Standard normal CDF Φ(x) = erfc(−x/√2)/2; relative error < 1e-14 for x <= 0."""
    return 0.5 * erfc(np.asarray(x, dtype=np.float64) * (-1.0 / math.sqrt(2.0)))


def _poly(coefs: tuple[float, ...], x: FloatArray) -> FloatArray:
    # Horner, in place after the first step (the same products and sums as acc = acc·x + c).
    acc = coefs[0] * x
    acc += coefs[1]
    for c in coefs[2:]:
        acc *= x
        acc += c
    return acc


def _ppf_lower(p: FloatArray) -> FloatArray:
    """Φ⁻¹(p) for p in (0, 0.5]: Acklam's rational form, then one Halley step."""
    q = p - 0.5
    r = q * q
    x = q * _poly(ACKLAM_A, r) / _poly((*ACKLAM_B, 1.0), r)
    tail = p < PPF_P_LOW
    if tail.any():
        # The tail form only where needed: typically a few percent of the draws.
        s = np.sqrt(-2.0 * np.log(p[tail]))
        x[tail] = _poly(ACKLAM_C, s) / _poly((*ACKLAM_D, 1.0), s)
    # Halley: e = Φ(x) - p relative to p is accurate here because Φ is accurate in its lower tail.
    e = norm_cdf(x) - p
    u = e * math.sqrt(2.0 * math.pi) * np.exp(0.5 * np.minimum(x * x, 1400.0))
    # Past the table (Φ < 1e-295) the CDF is 0 and a Halley step would be garbage.
    return np.where(x > -36.0, x - u / (1.0 + 0.5 * x * u), x)


def norm_ppf(p: npt.ArrayLike) -> FloatArray:
    """Inverse standard normal CDF Φ⁻¹(p), relative error ~1e-15 for p in (0, 1).

    Parameters
    ----------
    p : array_like
        Probabilities; 0 and 1 map to ∓inf.

    Returns
    -------
    ndarray
        x with Φ(x) = p, same shape as ``p``. The upper half uses Φ⁻¹(p) = −Φ⁻¹(1 − p), where
        1 − p is exact in floating point for p >= 0.5.
    """
    p = np.asarray(p, dtype=np.float64)
    upper = p > 0.5
    lower_p = np.minimum(np.maximum(np.where(upper, 1.0 - p, p), 1e-300), 0.5)
    x = _ppf_lower(lower_p)
    x = np.where(upper, -x, x)
    x = np.where(p <= 0.0, -np.inf, x)
    return np.where(p >= 1.0, np.inf, x)


def truncated_normal_mean_score(
    mean: FloatArray, sigma: FloatArray, low: float, high: float, x: FloatArray
) -> FloatArray:
    """∂/∂mean of log p(x) for N(mean, sigma) truncated to [low, high]: the exact score.

    log p = −(x − mean)²/(2σ²) − log σ√(2π) − log Z, Z = Φ(β) − Φ(α), α = (low − mean)/σ,
    β = (high − mean)/σ, so the score is (x − mean)/σ² − (φ(α) − φ(β))/(σ·Z). The first term
    alone (what eq. 14 prints) has a non-zero mean whenever the truncation is felt.
    """
    _, _, pdf_lo, pdf_hi, z = _bounds_pdf_mass(mean, sigma, low, high)
    return (x - mean) / np.square(sigma) - (pdf_lo - pdf_hi) / (sigma * z)


def _bounds_pdf_mass(
    mean: FloatArray, sigma: FloatArray, low: float, high: float
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:
    """α, β, φ(α), φ(β) and the mass Z = Φ(β) − Φ(α) (≥ 1e-300) of N(mean, σ) on [low, high]:
    what both exact scores need."""
    alpha, beta, cdf_lo, cdf_hi = _bounds_cdf(mean, sigma, low, high)
    inv_sqrt_2pi = 1.0 / math.sqrt(2.0 * math.pi)
    pdf_lo, pdf_hi = (np.exp(-0.5 * t * t) * inv_sqrt_2pi for t in (alpha, beta))
    return alpha, beta, pdf_lo, pdf_hi, np.maximum(cdf_hi - cdf_lo, 1e-300)


def truncated_normal_scores(
    mean: FloatArray,
    sigma: FloatArray,
    low: float,
    high: float,
    x: FloatArray,
    *,
    truncated: bool | npt.NDArray[np.bool_] = True,
) -> tuple[FloatArray, FloatArray]:
    """σ × (∂/∂mean, ∂/∂σ) of log p(x) for N(mean, σ) truncated to [low, high].

    With t = (x − mean)/σ, α = (low − mean)/σ, β = (high − mean)/σ, Z = Φ(β) − Φ(α) and
    log p = −t²/2 − log σ − log Z − log √(2π):

        σ·∂log p/∂mean = t − (φ(α) − φ(β))/Z
        σ·∂log p/∂σ    = t² − 1 − (α·φ(α) − β·φ(β))/Z

    (∂Z/∂mean = (φ(α) − φ(β))/σ, ∂Z/∂σ = (α·φ(α) − β·φ(β))/σ). Returned multiplied by σ so that
    a caller whose σ is tiny (eq. 13 with the noise scaled by the sigmoid, where σ·sigmoid can
    be ~1e-305) never divides by σ² itself. ``truncated`` False (elementwise): the untruncated
    normal's scores t and t² − 1 (eq. 14 as printed, extended to σ).
    """
    alpha, beta, pdf_lo, pdf_hi, z = _bounds_pdf_mass(mean, sigma, low, high)
    t = (x - mean) / sigma
    # α·φ(α) with α = −∞ is 0·∞: φ is exactly 0 there, and so is the product.
    a_pdf = np.where(pdf_lo > 0.0, alpha * pdf_lo, 0.0)
    b_pdf = np.where(pdf_hi > 0.0, beta * pdf_hi, 0.0)
    on = np.asarray(truncated, dtype=bool)
    d_mean = t - np.where(on, (pdf_lo - pdf_hi) / z, 0.0)
    d_sigma = t * t - 1.0 - np.where(on, (a_pdf - b_pdf) / z, 0.0)
    return d_mean, d_sigma


def _bounds_cdf(
    mean: FloatArray, sigma: FloatArray, low: float, high: float
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """α, β (the standardised bounds) and Φ(α), Φ(β), with one CDF call for both bounds: the
    per-call overhead dominates at lane counts ~1e3.

    α and β are clipped to ±`BOUND_CLIP`: Φ there is exactly 0 or 1 and φ exactly 0 (erfc is 0
    beyond 26·√2 = 36.8), as at any larger bound, so nothing changes but that a bound of
    ~1e305 (σ·sigmoid ~1e-305 under ``RadioSpec.sigmoid_noise``) never reaches the erfcx
    table's integer index."""
    n = mean.shape[0]
    ab = np.concatenate([(low - mean) / sigma, (high - mean) / sigma])
    np.clip(ab, -BOUND_CLIP, BOUND_CLIP, out=ab)
    cdf = norm_cdf(ab)
    return ab[:n], ab[n:], cdf[:n], cdf[n:]


def truncated_normal(
    mean: FloatArray, sigma: FloatArray, low: float, high: float, uniform: FloatArray
) -> FloatArray:
    """Draw N(mean, sigma) truncated to [low, high] by the inverse CDF of a uniform draw.

    Parameters
    ----------
    mean, sigma : ndarray
        Mean and standard deviation of the untruncated normal; ``sigma > 0`` [-].
    low, high : float
        Truncation bounds, ``low < high``.
    uniform : ndarray
        Pre-drawn U(0, 1) variates, one per element [-].

    Returns
    -------
    ndarray
        Draws in [low, high]: mean + sigma·Φ⁻¹(Φ(α) + U·(Φ(β) − Φ(α))), α, β the standardised
        bounds.
    """
    _, _, cdf_lo, cdf_hi = _bounds_cdf(mean, sigma, low, high)
    p = cdf_lo + uniform * (cdf_hi - cdf_lo)
    return np.minimum(np.maximum(mean + sigma * norm_ppf(p), low), high)
