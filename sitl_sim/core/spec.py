"""The simulated truth: frozen specs of the radio, the aircraft and the sensor field.

These are what a world file (``missions/*/world.yaml``) holds and what only the simulator reads.
Paper-scale values are the defaults (docs/MODEL.md); units are in the names.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

__all__ = ["AircraftSpec", "NodeTruth", "NoiseSource", "RadioSpec", "World"]


@dataclass(frozen=True, slots=True, kw_only=True)
class RadioSpec:
    """Radio constants of eqs. (1)-(4)."""

    path_loss_exp: float = 2.5
    """Propagation decay ε in eq. (2) [-]. Not stated in the paper; calibrated (docs/MODEL.md)."""
    p_max_w: float = 150.0
    """Node transmit power ceiling P_max [W]; also the reference power P0 of eq. (2)."""
    noise_w: float = 2.0
    """Background noise N of eq. (1) [W]."""
    bandwidth_hz: float = 1.0
    """β of eq. (4) [Hz]: rate = β log2(1 + SNR) [bit/s]."""
    d0_m: float = 1.0
    """Reference distance d0 of eq. (2) [m]; distances are clamped at it."""
    interference_duty: float = 1.0
    """Share of P_max at which other nodes that still hold data interfere [-] (costs them
    nothing)."""
    truncated_eligibility: bool = True
    """Nodes report the exact score of the truncated normal they draw from: eq. (14) with the
    truncation normaliser's derivative added (docs/MODEL.md "Eligibility": eq. 14 as printed is
    biased toward P_target = 0); false = eq. (14) as printed."""
    sigmoid_noise: bool = True
    """Nodes scale eq. (13)'s exploration std by the sigmoid as they do its mean:
    u ~ N(P_target·g, σ·g) on [0, 1], g = 1/(1 + e^{φ(R_T − s)}), so a node below its threshold
    is silent and R_T keeps a score at P_target = 0 (docs/MODEL.md "Eq. (13) with the noise
    scaled by the sigmoid"); false = eq. (13) as printed (std σ), which a world file without
    the key means (`sitl_sim.worldfile.OLDER_WORLD_VALUES`)."""


@dataclass(frozen=True, slots=True, kw_only=True)
class AircraftSpec:
    """Kinematics and guidance constants (paper §II-III)."""

    speed_mps: float = 1.0
    """Constant airspeed v [m/s]."""
    max_turn_rate_dps: float = 20.0
    """Turn-rate limit ω [deg/s]; the minimum turn radius is v/ω."""
    altitude_m: float = 3.0
    """Constant flight altitude above the nodes' plane z = 0 [m]."""
    dt_s: float = 0.25
    """Simulation time step Δt [s]."""
    loiter_clockwise: bool = True
    """Loiter direction about a waypoint (ArduPlane default: clockwise)."""
    acceptance_radius_m: float = 1.0
    """A tour ends when the aircraft comes within this distance of the end point c [m]."""

    @property
    def max_turn_rate_rps(self) -> float:
        """ω in [rad/s]."""
        return math.radians(self.max_turn_rate_dps)

    @property
    def turn_radius_m(self) -> float:
        """Minimum turn radius r = v/ω [m]."""
        return self.speed_mps / self.max_turn_rate_rps


@dataclass(frozen=True, slots=True, kw_only=True)
class NodeTruth:
    """One sensor node as it really is."""

    id: str
    position_m: tuple[float, float]
    """True position (x east, y north) [m]; nodes sit at z = 0."""
    dipole: tuple[float, float, float]
    """Unit vector of the node's dipole axis (fixed, random on the sphere) [-]."""
    req_bits: float
    """Data the node must deliver each tour [bit]."""


@dataclass(frozen=True, slots=True, kw_only=True)
class NoiseSource:
    """An isotropic point noise source n_i of eq. (1)."""

    position_m: tuple[float, float, float]
    """Position (x, y, z) [m]."""
    power_w: float
    """Reference power P0 of the source [W]."""


@dataclass(frozen=True, slots=True, kw_only=True)
class World:
    """One problem: the truth of the field plus the tour's start and end points."""

    name: str = "world"
    radio: RadioSpec = field(default_factory=RadioSpec)
    aircraft: AircraftSpec = field(default_factory=AircraftSpec)
    nodes: tuple[NodeTruth, ...] = ()
    noise_sources: tuple[NoiseSource, ...] = ()
    start_m: tuple[float, float] = (-20.0, 0.0)
    """Tour start a (x, y) [m]."""
    end_m: tuple[float, float] = (20.0, 0.0)
    """Tour end c (x, y) [m]."""
