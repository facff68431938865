"""Waypoint-placement policy, eqs. (8)-(9): Gaussian exploration about the learned waypoints.

θ_w = [x1 y1 … xm ym] [m] in tour order; each trial flies u = θ_w + N(0, σ_w² I). With an
isotropic Σ = σ_w² I, eq. (9)'s ½(Σ⁻¹ + Σ⁻ᵀ)(u − θ) is (u − θ)/σ_w².
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ferry_gcs.learning.types import FloatArray

__all__ = ["WaypointSample", "grad_log_prob", "log_prob", "sample_waypoints"]


@dataclass(frozen=True, slots=True, kw_only=True)
class WaypointSample:
    """One draw of eq. (8) and its characteristic eligibility, eq. (9)."""

    u_m: FloatArray
    """Flown waypoints u [m], same shape as θ_w."""
    grad_log_prob: FloatArray
    """∇_θ log π(u; θ_w) [1/m], same shape as θ_w."""


def sample_waypoints(
    theta: FloatArray, sigma: float, *, rng: np.random.Generator
) -> WaypointSample:
    """Draw the flown waypoints u ~ N(θ_w, σ_w² I), eq. (8).

    Parameters
    ----------
    theta : ndarray, any shape (usually (m, 2))
        Learned waypoints θ_w [m].
    sigma : float
        Exploration std σ_w [m]; 0 flies θ_w exactly (and the eligibility is 0).
    rng : numpy.random.Generator
        The exploration stream.
    """
    theta = np.asarray(theta, dtype=np.float64)
    u_m = theta + sigma * rng.standard_normal(theta.shape)
    grad = grad_log_prob(theta, u_m, sigma) if sigma > 0 else np.zeros_like(theta)
    return WaypointSample(u_m=u_m, grad_log_prob=grad)


def log_prob(theta: FloatArray, u_m: FloatArray, sigma: float) -> float:
    """log N(u; θ_w, σ_w² I), the log density behind eq. (9) [log(1/m^k)]."""
    diff = np.asarray(u_m, dtype=np.float64) - np.asarray(theta, dtype=np.float64)
    k = diff.size
    return float(-0.5 * np.sum(diff**2) / sigma**2 - k * np.log(sigma * np.sqrt(2.0 * np.pi)))


def grad_log_prob(theta: FloatArray, u_m: FloatArray, sigma: float) -> FloatArray:
    """∇_θ log π(u; θ_w) = (u − θ_w)/σ_w², eq. (9) with Σ = σ_w² I [1/m]."""
    return (np.asarray(u_m, dtype=np.float64) - np.asarray(theta, dtype=np.float64)) / sigma**2
