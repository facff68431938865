"""Autodetect, §V-E: score the metapolicy against PGRL's own updates to decide whether it steers.

After each PGRL power update Δ∇θ, compare it with the metapolicy's mean proposal Δμθ for the same
μ-state: δ is the unsigned angle between them, in [0, π]. With r_μ the metareward that followed:

    r_μ >  τ (∇ good):  +1 if δ ≤ π/4,  −1 if δ ≥ 3π/4
    r_μ < −τ (∇ bad):   −1 if δ ≤ π/4,  +1 if δ ≥ 3π/4
    otherwise: no score (the ambiguous cases are discarded, not counted as 0).

The paper prints π/2 and 3π/2; an unsigned angle cannot exceed π and the text discards the cases
near π/2, hence docs/MODEL.md's π/4 / 3π/4. Run quality = mean score of the run; it is smoothed
across runs, q ← 0.9·q + 0.1·q_run, and the metapolicy steers the next run only while q > 0.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from ferry_gcs.learning.types import FloatArray

__all__ = ["resolve_tau", "run_quality", "score", "smooth_quality", "unsigned_angle_rad"]

_AGREE_RAD = math.pi / 4.0
_OPPOSE_RAD = 3.0 * math.pi / 4.0


def unsigned_angle_rad(a: FloatArray, b: FloatArray) -> float | None:
    """Unsigned angle δ between two update vectors [rad], in [0, π]; None if either is zero."""
    a = np.asarray(a, dtype=np.float64).ravel()
    b = np.asarray(b, dtype=np.float64).ravel()
    na, nb = float(np.linalg.norm(a)), float(np.linalg.norm(b))
    if na == 0.0 or nb == 0.0:
        return None
    # Clip: rounding can push the cosine of parallel vectors a hair past ±1.
    return math.acos(min(1.0, max(-1.0, float(np.dot(a, b)) / (na * nb))))


def score(delta_rad: float, r_mu: float, tau: float) -> int | None:
    """Score of one comparison, §V-E's table: +1, −1, or None (no score).

    Parameters
    ----------
    delta_rad : float
        Unsigned angle δ between the PGRL step and the metapolicy's mean proposal [rad].
    r_mu : float
        The metareward that followed the PGRL step, eq. (20) [reward units].
    tau : float
        Threshold τ ≥ 0 [reward units].
    """
    if r_mu > tau:
        sign = 1
    elif r_mu < -tau:
        sign = -1
    else:
        return None
    if delta_rad <= _AGREE_RAD:
        return sign
    if delta_rad >= _OPPOSE_RAD:
        return -sign
    return None


def run_quality(scores: Sequence[int]) -> float:
    """Mean score over a run; a run with no scored comparison is neutral (0)."""
    return float(np.mean(scores)) if len(scores) else 0.0


def smooth_quality(quality: float, q_run: float, smoothing: float) -> float:
    """Exponential smoothing across runs: q ← s·q + (1 − s)·q_run (s = 0.9 in the paper)."""
    return smoothing * quality + (1.0 - smoothing) * q_run


def resolve_tau(tau_abs: float | None, tau_factor: float, reference_energy_j: float) -> float:
    """τ: the absolute value if given, else tau_factor × the problem's Reference energy.

    τ = 1000 ≈ 0.21 × 4700 on the paper's single-node problems; five-node Reference tours use
    ≈ 38 000, so a fixed τ would not transfer (docs/MODEL.md).
    """
    if tau_abs is not None:
        return float(tau_abs)
    return float(tau_factor) * float(reference_energy_j)
