"""What an experiment job returns: plain arrays per experiment, stacked over experiments.

Axes: e = experiment, a = algorithm (the protocol's order), r = run, t = trial. Everything is
float64/bool numpy so a job's result crosses a process boundary by pickling, and stacking the
experiments in index order makes the summary independent of how they were spread over jobs.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np

from ferry_gcs.learning.types import FloatArray
from sitl_sim.core import World

__all__ = ["ExperimentRecord", "LabResults", "SampleTour", "stack"]


@dataclass(frozen=True, slots=True, kw_only=True)
class SampleTour:
    """One flown trajectory kept for the plots (Fig. 2 / Fig. 6 left)."""

    algorithm: str
    x_m: FloatArray
    y_m: FloatArray
    power_w: FloatArray
    """(k,) transmit power of the served node in each step [W] (0 when none transmits)."""
    waypoints_m: FloatArray
    """(m, 2) flown waypoints in tour order [m]."""
    assumed_m: FloatArray
    """(n, 2) assumed node positions (the Reference waypoints) [m]."""
    world: World
    """The problem's truth (true nodes, dipoles, radio, start and end)."""


@dataclass(frozen=True, slots=True, kw_only=True)
class ExperimentRecord:
    """All runs of one experiment, every algorithm."""

    index: int
    """The experiment's index e (its seed is SeedSequence(seed).spawn(E)[e])."""
    energy_j: FloatArray
    """(A, R, T) total node energy of each trial [J]."""
    length_m: FloatArray
    """(A, R, T) flown length of each trial [m]."""
    reference_energy_j: FloatArray
    """(R,) the problem's Reference tour energy [J]."""
    reference_length_m: FloatArray
    """(R,) the problem's Reference tour length [m]."""
    d_max_m: FloatArray
    """(R,) soft range limit of each run [m]."""
    quality: FloatArray
    """(A, R) smoothed metapolicy quality after each run (0 for non-meta algorithms)."""
    theta_meta: FloatArray
    """(A, R, 2, 2) Θ after each run (row 0 weights, row 1 biases; columns P_target, R_T)."""
    shannon_efficiency: FloatArray
    """(A, R) E_oracle/E_flown of each run's last trial."""
    per_bit_bound_j: FloatArray
    """(R,) analytic per-bit lower bound [J]."""
    flight_time_bound_j: FloatArray
    """(R,) flight-time lower bound with T = d_max/v [J]."""
    oracle_reference_j: FloatArray
    """(R,) water-filling oracle over the Reference tour's probe log [J]."""
    best_policy_j: FloatArray
    """(R,) best noise-free in-class energy with d ≤ d_max [J]; NaN where not searched."""
    best_policy_length_m: FloatArray
    """(R,) that tour's length [m]; NaN where not searched."""
    exploit_energy_j: FloatArray
    """(A, R) node energy of the learned mean policy flown after each run's last trial [J]."""
    exploit_length_m: FloatArray
    """(A, R) that tour's length [m]."""
    samples: tuple[SampleTour, ...] = field(default=())
    """Last-trial trajectories of the last run (experiment 0 only)."""


@dataclass(frozen=True, slots=True, kw_only=True)
class LabResults:
    """Every experiment of a lab run, stacked along a leading experiment axis."""

    name: str
    algorithms: tuple[str, ...]
    seed: int
    n_trials: int
    energy_j: FloatArray
    """(E, A, R, T)."""
    length_m: FloatArray
    """(E, A, R, T)."""
    reference_energy_j: FloatArray
    """(E, R)."""
    reference_length_m: FloatArray
    """(E, R)."""
    d_max_m: FloatArray
    """(E, R)."""
    quality: FloatArray
    """(E, A, R)."""
    theta_meta: FloatArray
    """(E, A, R, 2, 2)."""
    shannon_efficiency: FloatArray
    """(E, A, R)."""
    per_bit_bound_j: FloatArray
    flight_time_bound_j: FloatArray
    oracle_reference_j: FloatArray
    best_policy_j: FloatArray
    best_policy_length_m: FloatArray
    """(E, R) each."""
    exploit_energy_j: FloatArray
    """(E, A, R) the learned mean policy's tour after each run [J] (`ExperimentRecord`)."""
    exploit_length_m: FloatArray
    """(E, A, R) [m]."""
    samples: tuple[SampleTour, ...]
    rho: float = 3.0
    """Overrun exponent ρ of eq. (7), for the cost ratio."""

    @property
    def energy_ratio(self) -> FloatArray:
        """(E, A, R, T) trial energy over the same problem's Reference tour energy."""
        return self.energy_j / self.reference_energy_j[:, None, :, None]

    @property
    def length_ratio(self) -> FloatArray:
        """(E, A, R, T) trial length over the same problem's Reference tour length."""
        return self.length_m / self.reference_length_m[:, None, :, None]

    @property
    def cost_ratio(self) -> FloatArray:
        """(E, A, R, T) cost −r of eq. (7) (energy + overrun^ρ, φ = 1) over the Reference energy.

        The paper's "aggregate cost" (Fig. 3 right, Fig. 5): the Reference tour never overruns,
        so its cost is its energy.
        """
        over_m = np.maximum(0.0, self.length_m - self.d_max_m[:, None, :, None])
        return (self.energy_j + over_m**self.rho) / self.reference_energy_j[:, None, :, None]

    @property
    def exploit_energy_ratio(self) -> FloatArray:
        """(E, A, R) the exploit tour's energy over the run's Reference tour energy."""
        return self.exploit_energy_j / self.reference_energy_j[:, None, :]

    @property
    def exploit_length_ratio(self) -> FloatArray:
        """(E, A, R) the exploit tour's length over the run's Reference tour length."""
        return self.exploit_length_m / self.reference_length_m[:, None, :]

    @property
    def exploit_overrun(self) -> np.ndarray:
        """(E, A, R) bool: the exploit tour flew further than d_max."""
        return self.exploit_length_m > self.d_max_m[:, None, :]

    @property
    def overrun(self) -> np.ndarray:
        """(E, A, R, T) bool: the trial flew further than d_max."""
        return self.length_m > self.d_max_m[:, None, :, None]


_STACKED = [f.name for f in fields(ExperimentRecord) if f.name not in ("index", "samples")]


def stack(
    records: list[ExperimentRecord],
    *,
    name: str,
    algorithms: tuple[str, ...],
    seed: int,
    rho: float = 3.0,
) -> LabResults:
    """Stack experiment records in index order (whatever order the jobs returned them in)."""
    ordered = sorted(records, key=lambda r: r.index)
    if [r.index for r in ordered] != list(range(len(ordered))):
        raise ValueError(f"experiment indices {[r.index for r in ordered]} are not 0..E-1")
    arrays: dict[str, Any] = {k: np.stack([getattr(r, k) for r in ordered]) for k in _STACKED}
    samples = tuple(s for r in ordered for s in r.samples)
    return LabResults(
        name=name,
        algorithms=algorithms,
        seed=seed,
        n_trials=int(arrays["energy_j"].shape[-1]),
        samples=samples,
        rho=rho,
        **arrays,
    )
