"""Finite-difference check of a policy's ∇ log π (Gymnasium's env_checker pattern).

Tests call it for every policy (waypoint, power, metapolicy); so can users who write a new policy.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ferry_gcs.learning.types import FloatArray

__all__ = ["PolicyCheck", "check_policy"]


@dataclass(frozen=True, slots=True, kw_only=True)
class PolicyCheck:
    """Outcome of `check_policy`."""

    analytic: FloatArray
    """grad_log_prob(θ), flattened."""
    numeric: FloatArray
    """Central differences of log π at θ, flattened."""
    max_abs_error: float
    ok: bool
    """Every element within atol + rtol·|numeric|."""


def check_policy(
    log_prob: Callable[[FloatArray], float],
    grad_log_prob: Callable[[FloatArray], FloatArray],
    theta: FloatArray,
    *,
    step: float = 1e-6,
    rtol: float = 1e-5,
    atol: float = 1e-7,
) -> PolicyCheck:
    """Compare ``grad_log_prob(θ)`` with central finite differences of ``log_prob``.

    Parameters
    ----------
    log_prob : callable θ -> float
        log π(u|s; θ) with the action(s) u and state(s) s bound (a closure).
    grad_log_prob : callable θ -> ndarray, shape of θ
        The analytic gradient under test.
    theta : ndarray
        Where to check; any shape (flattened internally).
    step : float
        Central-difference half width h, per element, in θ's units.
    rtol, atol : float
        Tolerance of the comparison.
    """
    theta = np.asarray(theta, dtype=np.float64)
    flat = theta.ravel()
    numeric = np.empty_like(flat)
    for i in range(flat.size):
        up, down = flat.copy(), flat.copy()
        up[i] += step
        down[i] -= step
        numeric[i] = (log_prob(up.reshape(theta.shape)) - log_prob(down.reshape(theta.shape))) / (
            2.0 * step
        )
    analytic = np.asarray(grad_log_prob(theta), dtype=np.float64).ravel()
    if analytic.shape != numeric.shape:
        raise ValueError(f"grad_log_prob returned {analytic.size} values for {flat.size} params")
    err = np.abs(analytic - numeric)
    ok = bool(np.all(err <= atol + rtol * np.abs(numeric)))
    return PolicyCheck(analytic=analytic, numeric=numeric, max_abs_error=float(err.max()), ok=ok)
