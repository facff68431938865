"""Lower bounds on a tour's node energy (docs/MODEL.md "Lower bounds"): a learner's gap is a number.

Pure numpy. Three bounds, from loosest to tightest:

- **per bit**: log2(1 + x) ≤ x/ln 2, so one bit costs at least N·ln2/(β·g_max) joules and
  E ≥ req·N·ln2/(β·g_max), with g_max the largest channel gain P_rx/P_tx anywhere on the flight
  plane;
- **flight time**: with at most T = d_max/v seconds of contact and gain ≤ g_max, Jensen makes a
  constant power optimal: β·T·log2(1 + g_max·P/N) = req gives
  E ≥ (N·T/g_max)·(2^{req/(β·T)} − 1);
- **water-filling oracle** over a flown trajectory's probe-SNR log s_k (linear, at P_max): the
  energy-optimal schedule for the bits req is P*_k = clip(λ − P_max/s_k, 0, P_max), with λ set by
  bisection so that Σ_k β·Δt·log2(1 + s_k·P*_k/P_max) = req. The flown schedule is one feasible
  point of the same problem (its SNR at power u·P_max is u·s_k), so E_oracle ≤ E_flown, and
  E_oracle / E_flown is the flight's "Shannon efficiency".

Derivation of the threshold rule: minimise Σ P_k·Δt − μ·Σ β·Δt·log2(1 + s_k P_k/P_max); the
stationarity condition 1 = (μβ/ln 2)·(s_k/P_max)/(1 + s_k P_k/P_max) gives
P_k = μβ/ln 2 − P_max/s_k =: λ − P_max/s_k, clipped to the box [0, P_max] (KKT).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ferry_gcs.learning.types import FloatArray

__all__ = [
    "OracleEnergy",
    "flight_time_bound_j",
    "max_channel_gain",
    "per_bit_bound_j",
    "water_filling_energy_j",
]

_BISECTION_STEPS = 200
"""Most halvings of the λ bracket (200 take any double bracket down to its last ulp)."""
_REL_TOL = 1e-13
"""Stop once every bracket is this narrow relative to λ: energies then agree to ~1e-12."""


@dataclass(frozen=True, slots=True, kw_only=True)
class OracleEnergy:
    """The water-filling oracle of a batch of (node, flight) rows."""

    energy_j: FloatArray
    """(B,) minimum energy to deliver req over the logged probes [J]; inf where infeasible."""
    lam_w: FloatArray
    """(B,) water level λ [W] (P_max + max P_max/s_k where even full power falls short)."""
    feasible: np.ndarray
    """(B,) bool: full power over the whole log delivers at least req."""


def max_channel_gain(altitude_m: float, path_loss_exp: float, d0_m: float = 1.0) -> float:
    """Largest channel gain g = P_rx/P_tx on the flight plane, eqs. (2)-(3) [-].

    The aircraft is never closer than its altitude h to a node at z = 0, the dipole factor
    sin²ξ_ab·sin²ξ_ba is at most 1, and distances are clamped at d0, so g ≤ (d0/max(h, d0))^ε.
    """
    return (d0_m / max(altitude_m, d0_m)) ** path_loss_exp


def per_bit_bound_j(req_bits: float, *, noise_w: float, bandwidth_hz: float, g_max: float) -> float:
    """E ≥ req·N·ln2/(β·g_max): the energy of req bits at the best gain with no time limit [J]."""
    return req_bits * noise_w * math.log(2.0) / (bandwidth_hz * g_max)


def flight_time_bound_j(
    req_bits: float, *, flight_time_s: float, noise_w: float, bandwidth_hz: float, g_max: float
) -> float:
    """E ≥ (N·T/g_max)·(2^{req/(β·T)} − 1): req bits in at most T seconds at gain ≤ g_max [J]."""
    t = flight_time_s
    return noise_w * t / g_max * (2.0 ** (req_bits / (bandwidth_hz * t)) - 1.0)


def _floor_w(s: FloatArray, p_max_w: float) -> FloatArray:
    """P_max/s_k: the water-filling floor [W]; inf where s = 0 (padding or no link)."""
    return np.where(s > 0.0, p_max_w / np.where(s > 0.0, s, 1.0), np.inf)


def _power_w(lam_w: FloatArray, floor_w: FloatArray, p_max_w: float) -> FloatArray:
    """P*_k = clip(λ − P_max/s_k, 0, P_max) per row and step [W]."""
    return np.clip(lam_w[:, None] - floor_w, 0.0, p_max_w)


def _row_sum(x: FloatArray) -> FloatArray:
    """Left-to-right sum of each row: unlike pairwise ``sum``, trailing zero padding cannot
    change the rounding, so a row's result does not depend on the batch it is computed in."""
    return np.cumsum(x, axis=1)[:, -1]


def _bits(power_w: FloatArray, s: FloatArray, p_max_w: float, step_bits: float) -> FloatArray:
    """Σ_k β·Δt·log2(1 + s_k·P_k/P_max) per row [bit]."""
    return step_bits * _row_sum(np.log2(1.0 + s * power_w / p_max_w))


def water_filling_energy_j(
    probe_snr_db: FloatArray,
    req_bits: FloatArray,
    *,
    dt_s: float,
    p_max_w: float,
    bandwidth_hz: float,
) -> OracleEnergy:
    """Minimum energy to deliver req over a logged probe-SNR trace, the threshold rule above.

    Parameters
    ----------
    probe_snr_db : ndarray, shape (B, K)
        Probe SNR at P_max of each row (one node of one flight) at each of K steps [dB];
        NaN or -inf pads rows of different lengths (no link in that step).
    req_bits : ndarray, shape (B,)
        Data each row must deliver [bit].
    dt_s : float
        Step length Δt [s].
    p_max_w : float
        Transmit power ceiling P_max [W].
    bandwidth_hz : float
        β of eq. (4) [Hz].

    Returns
    -------
    OracleEnergy
        Energy Σ_k P*_k·Δt per row; inf where full power cannot deliver req.
    """
    snr_db = np.atleast_2d(np.asarray(probe_snr_db, dtype=np.float64))
    req = np.broadcast_to(np.asarray(req_bits, dtype=np.float64), snr_db.shape[:1])
    s = np.where(np.isfinite(snr_db), 10.0 ** (np.nan_to_num(snr_db, nan=0.0) / 10.0), 0.0)
    step_bits = bandwidth_hz * dt_s
    floor_w = _floor_w(s, p_max_w)
    # At λ = P_max + max_k P_max/s_k every linked step is at full power: the top of the bracket.
    linked = np.isfinite(floor_w)
    hi = p_max_w + np.where(linked, floor_w, 0.0).max(axis=1, initial=0.0)
    feasible = _bits(_power_w(hi, floor_w, p_max_w), s, p_max_w, step_bits) >= req
    lo = np.zeros_like(hi)
    for _ in range(_BISECTION_STEPS):
        # A row stops once its own bracket is narrow, never because of other rows.
        active = hi - lo > _REL_TOL * hi
        if not active.any():
            break
        mid = 0.5 * (lo + hi)
        short = _bits(_power_w(mid, floor_w, p_max_w), s, p_max_w, step_bits) < req
        lo = np.where(active & short, mid, lo)
        hi = np.where(active & ~short, mid, hi)
    power_w = _power_w(hi, floor_w, p_max_w)
    energy = np.where(feasible, _row_sum(power_w) * dt_s, np.inf)
    return OracleEnergy(energy_j=energy, lam_w=hi, feasible=feasible)
