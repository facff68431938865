"""The base reward of one trial, eq. (7): node energy plus a soft range penalty."""

from __future__ import annotations

import functools
from collections.abc import Sequence

import numpy as np

from ferry_gcs.learning.trial import TourReport
from ferry_gcs.learning.types import FloatArray

__all__ = ["reward", "tour_reward"]


def reward(
    length_m: float,
    energies_j: Sequence[float],
    d_max_m: float,
    *,
    rho: float = 3.0,
    phi: Sequence[float] | None = None,
) -> float:
    """Trial reward r of eq. (7).

    r = −( max(0, d − d_max)^ρ + Σ_j φ_j·E_j )

    Parameters
    ----------
    length_m : float
        Flown tour length d [m].
    energies_j : sequence of float, length n_nodes
        Transmit energy E_j = Σ_k P_jk·Δt of each node [J].
    d_max_m : float
        Soft maximum tour length d_max [m].
    rho : float
        Overrun exponent ρ [-]; 3 makes the overrun a cliff (docs/MODEL.md).
    phi : sequence of float, optional
        Energy weight φ_j per node [1/J]; default 1 for every node.

    Returns
    -------
    float
        The reward r (≤ 0; higher is better).
    """
    energy = np.asarray(energies_j, dtype=np.float64)
    weights = _ones(energy.shape) if phi is None else np.asarray(phi, dtype=np.float64)
    if weights.shape != energy.shape:
        raise ValueError(f"phi has shape {weights.shape}, energies {energy.shape}")
    overrun_m = max(0.0, float(length_m) - float(d_max_m))
    overrun_cost: float = overrun_m**rho
    return -(overrun_cost + float(np.dot(weights, energy)))


@functools.cache
def _ones(shape: tuple[int, ...]) -> FloatArray:
    """Unit weights φ_j = 1 of a shape (read-only, made once per shape)."""
    ones = np.ones(shape)
    ones.flags.writeable = False
    return ones


def tour_reward(
    report: TourReport, d_max_m: float, *, rho: float = 3.0, phi: Sequence[float] | None = None
) -> float:
    """Eq. (7) applied to a flown tour's report; see `reward`."""
    return reward(report.length_m, [n.energy_j for n in report.nodes], d_max_m, rho=rho, phi=phi)
