"""What one trial exchanges with the world: the proposal flown and the tour report returned.

Pure data. The daemon fills a ``TourReport`` from MAVLink (FERRY_TOUR_SUMMARY/NODE); the lab
fills it from ``sitl_sim.core.fly_tours``. The learner sees nothing else: it is model-free.
Node tuples are in the MISSION's node order. (The SITL's own record of what its radio sends is
``sitl_sim.vehicle.radio.RadioTourReport``; the two sides share only the wire messages.)
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["NodeReport", "PowerParams", "Proposal", "TourReport"]


@dataclass(frozen=True, slots=True, kw_only=True)
class PowerParams:
    """One node's power policy, eq. (13): what the GCS pushes to the node as params."""

    p_target_frac: float
    """P_target as a fraction of P_max [-], in [0, 1] (param P_TARGET)."""
    rt_db: float
    """Probe-SNR threshold R_T [dB] (param RT_DB); -inf disables the threshold."""
    sigma_frac: float
    """Exploration σ as a fraction of P_max [-] (param SIGMA); 0 = deterministic power."""
    phi_per_db: float = 1.0
    """Sigmoid steepness φ [1/dB] (param PHI)."""


@dataclass(frozen=True, slots=True, kw_only=True)
class Proposal:
    """The next tour an agent wants flown."""

    waypoints_m: tuple[tuple[float, float], ...]
    """Flown waypoint per node, in tour order: u = θ_w + exploration draw, eq. (8) [m]."""
    power: tuple[PowerParams, ...]
    """Power policy per node, in mission node order."""
    learning_autopilot: bool = True
    """False: the Reference autopilot (target node only, full power)."""


@dataclass(frozen=True, slots=True, kw_only=True)
class NodeReport:
    """One node's part of a tour report."""

    energy_j: float
    """Transmit energy Σ P·Δt [J]."""
    delivered_bits: float
    """Data delivered to the aircraft [bit]."""
    req_bits: float
    """Data the node had to deliver [bit]."""
    eligibility: tuple[float, float]
    """Σ_k ∇ log π(u_k|s_k) over the tour's draws w.r.t. [P_target, R_T], eq. (14)."""


@dataclass(frozen=True, slots=True, kw_only=True)
class TourReport:
    """The reward telemetry of one flown tour."""

    tour_id: int
    length_m: float
    """Flown path length d from a to c [m]."""
    duration_s: float
    """Flight time [s]."""
    nodes: tuple[NodeReport, ...]
    failsafe: bool
    """d exceeded d_max during the tour (nodes then transmitted at P_max)."""
    aborted: bool = False
    """The tour was cut short (d_hardmax, link loss, RTL): never learn from it."""
