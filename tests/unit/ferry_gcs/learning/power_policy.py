"""Node transmit-power policy, eqs. (13)-(14): the tests' scalar transcription (not package code).

The nodes draw it in ``sitl_sim.core.field`` (numpy) and ``sitl_sim.core.compiled`` (numba);
this copy serves the finite-difference checks of eq. (14) and the learner's toy world
(``learning_toy.py``), which must not depend on the simulator's sampling.

θ_p = [P_target, R_T]: P_target is a fraction of P_max [-], R_T a probe-SNR threshold [dB]. In
state s (probe SNR [dB]) the node draws u ~ N(m, σ) truncated to [0, 1] with the sigmoid mean

    m = P_target / (1 + e^{φ(R_T − s)})                                          (13)

and transmits u·P_max. The eligibility is eq. (14) exactly as printed: the gradient of the
UNtruncated Gaussian log density (no truncation normaliser), so `log_prob` here is that density
too. The nodes (simulator / SITL) sum eq. (14) over their draws themselves.

`truncated_log_prob` / `truncated_grad_log_prob` are the EXACT score of the truncated draw (eq. 14
minus the normaliser's derivative). The nodes do not use them (docs/MODEL.md "Eligibility": eq. 14
as printed); they are the reference for that change: the printed score has mean (E[u] − m)/σ² > 0
per step near m = 0, which biases ĝ toward lower power at the cliff (docs/MODEL.md "Learner
calibration").
"""

from __future__ import annotations

import math

import numpy as np

from ferry_gcs.learning.types import FloatArray

__all__ = [
    "eligibility",
    "grad_log_prob",
    "log_prob",
    "mean_power_frac",
    "sample_power_frac",
    "truncated_grad_log_prob",
    "truncated_log_prob",
]

_MAX_REDRAWS = 64
"""Rejection rounds of the truncated draw; after them the rest is clipped (p < 1e-19 at σ = 0.2)."""


def _sigmoid_terms(
    theta: FloatArray, s_db: FloatArray, phi: float
) -> tuple[FloatArray, FloatArray]:
    """E = e^{φ(R_T − s)} and the mean m of eq. (13)."""
    p_target, rt_db = float(theta[0]), float(theta[1])
    # Clip the exponent: e^{700} is finite, and beyond it m is 0 to double precision anyway.
    expo = np.exp(np.minimum(phi * (rt_db - np.asarray(s_db, dtype=np.float64)), 700.0))
    return expo, p_target / (1.0 + expo)


def mean_power_frac(theta: FloatArray, s_db: FloatArray, phi: float) -> FloatArray:
    """Mean draw m = P_target / (1 + e^{φ(R_T − s)}) of eq. (13), fraction of P_max [-].

    Parameters
    ----------
    theta : ndarray, shape (2,)
        [P_target [-], R_T [dB]].
    s_db : ndarray, shape (k,)
        Probe SNR at P_max in each step [dB].
    phi : float
        Sigmoid steepness φ [1/dB].
    """
    return _sigmoid_terms(theta, s_db, phi)[1]


def log_prob(theta: FloatArray, s_db: FloatArray, u: FloatArray, sigma: float, phi: float) -> float:
    """Σ_k log N(u_k; m_k, σ²), untruncated, matching eq. (14) as printed.

    Parameters
    ----------
    theta : ndarray, shape (2,)
        [P_target [-], R_T [dB]].
    s_db, u : ndarray, shape (k,)
        Probe SNR [dB] and drawn power fraction [-] of each step.
    sigma : float
        Exploration std σ, fraction of P_max [-].
    phi : float
        Sigmoid steepness φ [1/dB].
    """
    m = mean_power_frac(theta, s_db, phi)
    diff = np.asarray(u, dtype=np.float64) - m
    return float(np.sum(-0.5 * diff**2 / sigma**2 - np.log(sigma * np.sqrt(2.0 * np.pi))))


def grad_log_prob(
    theta: FloatArray, s_db: FloatArray, u: FloatArray, sigma: float, phi: float
) -> FloatArray:
    """Per-step ∇_θ log π(u|s; θ), eq. (14) as printed.

    ∂/∂P_target = (u − m) / (σ²(1 + E)),
    ∂/∂R_T      = −P_target·φ·E·(u − m) / (σ²(1 + E)²),   E = e^{φ(R_T − s)}.

    Returns
    -------
    ndarray, shape (k, 2)
        Columns [∂/∂P_target [1], ∂/∂R_T [1/dB]] per step.
    """
    expo, m = _sigmoid_terms(theta, s_db, phi)
    resid = (np.asarray(u, dtype=np.float64) - m) / sigma**2
    d_p_target = resid / (1.0 + expo)
    d_rt = -float(theta[0]) * phi * expo * resid / (1.0 + expo) ** 2
    return np.stack([d_p_target, d_rt], axis=-1)


def eligibility(
    theta: FloatArray, s_db: FloatArray, u: FloatArray, sigma: float, phi: float
) -> FloatArray:
    """Σ_k ∇_θ log π(u_k|s_k; θ) over one tour's draws: what a node reports, shape (2,)."""
    return grad_log_prob(theta, s_db, u, sigma, phi).sum(axis=0)


def _std_normal_terms(m: FloatArray, sigma: float) -> tuple[FloatArray, FloatArray, FloatArray]:
    """α = −m/σ, β = (1 − m)/σ standardised bounds: Z = Φ(β) − Φ(α) and the pdfs φ(α), φ(β)."""
    alpha, beta = -m / sigma, (1.0 - m) / sigma
    cdf = np.vectorize(lambda x: 0.5 * math.erfc(-x / math.sqrt(2.0)), otypes=[np.float64])
    z = cdf(beta) - cdf(alpha)
    pdf_a, pdf_b = (np.exp(-0.5 * x * x) / math.sqrt(2.0 * math.pi) for x in (alpha, beta))
    return z, pdf_a, pdf_b


def truncated_log_prob(
    theta: FloatArray, s_db: FloatArray, u: FloatArray, sigma: float, phi: float
) -> float:
    """Σ_k log of the truncated density N(u_k; m_k, σ²)/(σ·Z_k) on [0, 1], eq. (13) exactly."""
    m = mean_power_frac(theta, s_db, phi)
    z = _std_normal_terms(m, sigma)[0]
    diff = np.asarray(u, dtype=np.float64) - m
    return float(np.sum(-0.5 * diff**2 / sigma**2 - np.log(sigma * np.sqrt(2.0 * np.pi) * z)))


def truncated_grad_log_prob(
    theta: FloatArray, s_db: FloatArray, u: FloatArray, sigma: float, phi: float
) -> FloatArray:
    """Per-step ∇_θ of `truncated_log_prob`: eq. (14) with (u − m)/σ² replaced by

    (u − m)/σ² − (φ(α) − φ(β))/(σ·Z),   α = −m/σ, β = (1 − m)/σ, Z = Φ(β) − Φ(α),

    the derivative of log Z w.r.t. the mean m (chained into P_target and R_T as in eq. 14).

    Returns
    -------
    ndarray, shape (k, 2)
        Columns [∂/∂P_target [1], ∂/∂R_T [1/dB]] per step.
    """
    expo, m = _sigmoid_terms(theta, s_db, phi)
    z, pdf_a, pdf_b = _std_normal_terms(m, sigma)
    resid = (np.asarray(u, dtype=np.float64) - m) / sigma**2 - (pdf_a - pdf_b) / (sigma * z)
    d_p_target = resid / (1.0 + expo)
    d_rt = -float(theta[0]) * phi * expo * resid / (1.0 + expo) ** 2
    return np.stack([d_p_target, d_rt], axis=-1)


def sample_power_frac(
    theta: FloatArray, s_db: FloatArray, sigma: float, phi: float, *, rng: np.random.Generator
) -> FloatArray:
    """Draw u ~ N(m, σ) truncated to [0, 1] for each step, eq. (13), by rejection.

    Parameters
    ----------
    theta : ndarray, shape (2,)
        [P_target [-], R_T [dB]].
    s_db : ndarray, shape (k,)
        Probe SNR [dB].
    sigma : float
        Exploration std [-]; 0 returns the mean (clipped to [0, 1]).
    phi : float
        Sigmoid steepness φ [1/dB].
    rng : numpy.random.Generator
        The node's exploration stream.

    Returns
    -------
    ndarray, shape (k,)
        Transmit power as a fraction of P_max [-].
    """
    m = mean_power_frac(theta, s_db, phi)
    u = m + sigma * rng.standard_normal(m.shape)
    for _ in range(_MAX_REDRAWS):
        bad = (u < 0.0) | (u > 1.0)
        if not bad.any():
            break
        u[bad] = m[bad] + sigma * rng.standard_normal(int(bad.sum()))
    return np.clip(u, 0.0, 1.0)
