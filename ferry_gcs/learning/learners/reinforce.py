"""Episodic REINFORCE for one epoch, eqs. (5)-(6), and the projection after every update.

For each parameter element i over the epoch's T trials (γ = 1 here, §IV-A):

    e_t  = Σ_k ∇_i log π(u_k|s_k; θ)            characteristic eligibility of trial t
    μ_i  = mean_t e_t                           the centring term μ_{Σ∇} of eq. (5)
    b_i  = Σ_t e_t² r_t / Σ_t e_t²              the weighted reward baseline of [26]
    g_i  = mean_t (e_t − μ_i)(r_t − b_i)         eq. (5)

and the policy moves a fixed length along g, eq. (6): θ ← θ + α·g/|g|.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ferry_gcs.learning.types import FloatArray

__all__ = ["ReinforceTerms", "ascend", "project", "reinforce_gradient"]


@dataclass(frozen=True, slots=True, kw_only=True)
class ReinforceTerms:
    """The named terms of eq. (5) for one epoch; every array has the parameter shape."""

    mu: FloatArray
    """μ_{Σ∇}: the mean eligibility over the epoch."""
    baseline: FloatArray
    """b_i: the eligibility²-weighted mean reward."""
    gradient: FloatArray
    """ĝ_i of eq. (5)."""


def reinforce_gradient(eligibility: FloatArray, rewards: FloatArray) -> ReinforceTerms:
    """Estimate the policy gradient of one epoch, eq. (5).

    Parameters
    ----------
    eligibility : ndarray, shape (T, ...)
        e_t per trial t and parameter element (any trailing shape).
    rewards : ndarray, shape (T,)
        Reward r_t of each trial, eq. (7).

    Returns
    -------
    ReinforceTerms
        μ, b and ĝ, each of shape eligibility.shape[1:].
    """
    e = np.asarray(eligibility, dtype=np.float64)
    r = np.asarray(rewards, dtype=np.float64)
    if e.ndim < 1 or e.shape[0] != r.shape[0] or r.ndim != 1:
        raise ValueError(f"eligibility {e.shape} and rewards {r.shape} disagree on T")
    r_b = r.reshape((-1,) + (1,) * (e.ndim - 1))
    # Every lane's agent calls this once per epoch on a few numbers: e² is squared once and the
    # reductions are the array methods np.sum/np.mean call (the same sums, bit for bit).
    mu = e.mean(axis=0)
    e2 = e**2
    weight = e2.sum(axis=0)
    # An element with zero eligibility in every trial carries no information: b is irrelevant
    # there (e_t − μ = 0), so use 0 rather than dividing by zero.
    informative = weight > 0.0
    safe = np.where(informative, weight, 1.0)
    baseline = np.where(informative, (e2 * r_b).sum(axis=0) / safe, 0.0)
    gradient = ((e - mu) * (r_b - baseline)).mean(axis=0)
    return ReinforceTerms(mu=mu, baseline=baseline, gradient=gradient)


def ascend(theta: FloatArray, grad: FloatArray, *, step_size: float) -> FloatArray:
    """Normalised gradient step, eq. (6): θ + α·g/|g| (θ unchanged when g = 0).

    Parameters
    ----------
    theta, grad : ndarray, same shape
        Parameters and gradient estimate; |g| is the 2-norm over all elements.
    step_size : float
        α of eq. (6), in θ's units.
    """
    theta = np.asarray(theta, dtype=np.float64)
    norm = float(np.linalg.norm(grad))
    if norm == 0.0:
        return theta.copy()
    return theta + step_size * np.asarray(grad, dtype=np.float64) / norm


def project(theta: FloatArray, lower: FloatArray, upper: FloatArray) -> FloatArray:
    """Clip θ into its box [lower, upper] (broadcast); done after every update."""
    return np.clip(np.asarray(theta, dtype=np.float64), lower, upper)
