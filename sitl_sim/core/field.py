"""The sensor field, one Δt at a time: who is served, the power drawn, data and energy (eqs. 1-4,
13, 14).

:func:`start_field` packs the per-lane constants; :func:`step_field` advances every lane by one
step given the aircraft pose, the current loiter's assigned node and whether the aircraft is on
that loiter's circle. The tour simulator (``tour.py``) calls it with its own simulated pose; the
SITL's external-autopilot mode calls it with a real autopilot's pose.

Per step, in order:

1. Probe SNR of every node at P_max at the pose (eq. 1; interferers = other nodes that still hold
   data at the start of the step).
2. Who is served (at most one node per lane):
   REFERENCE: the assigned node while it lacks data (also while approaching), else nobody.
   LEARNING: on the circle, the assigned node while it lacks data; elsewhere (approach, leg to c)
   the node with remaining data and the best probe SNR (first index on ties).
3. Failsafe latches once ``flown_m > d_max``: the served node transmits at P_max, no eligibility.
   Otherwise u ~ N(P_target·g, σ) truncated to [0, 1], g = 1/(1 + e^{φ(R_T − s)}) (s = probe
   SNR in dB), drawn by inverse CDF from the lane's pre-drawn uniform for this step (σ = 0:
   u = the mean); with ``RadioSpec.sigmoid_noise`` the std is σ·g too (a node below its
   threshold is silent). Eligibility adds eq. (14): as printed, or
   (``RadioSpec.truncated_eligibility``) with the truncated normal's exact score in place of
   (u − mean)/σ²; with ``sigmoid_noise`` the scores of mean and std both, chained through g.
4. Rate β·log2(1 + u·SNR_probe) for Δt; on the completing step only the fraction of Δt needed is
   charged. Energy += u·P_max·(charged time).

Randomness: the generators are arguments, one per lane, never part of the state:
:func:`start_field` and every :func:`step_field` take the same ``rngs``. Each lane consumes exactly
one uniform per step, served or not, from blocks of ``UNIFORM_BLOCK`` drawn with
``rngs[i].random(UNIFORM_BLOCK)``, so a lane's draws never depend on the other lanes of the
batch.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple, TypeVar

import numpy as np
import numpy.typing as npt

from sitl_sim.core import radio
from sitl_sim.core.kinematics import dorsal_axis
from sitl_sim.core.sampling import (
    truncated_normal,
    truncated_normal_mean_score,
    truncated_normal_scores,
)
from sitl_sim.core.spec import World

__all__ = [
    "EXP_CLIP",
    "UNIFORM_BLOCK",
    "FieldLanes",
    "FieldState",
    "Pose",
    "field_lanes",
    "pick",
    "start_field",
    "step_field",
]

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.intp]
BoolArray = npt.NDArray[np.bool_]
_ScalarT = TypeVar("_ScalarT", bound=np.generic)

UNIFORM_BLOCK = 128
"""Uniforms each lane draws from its rng at once (one is consumed per step) [-]."""
EXP_CLIP = 700.0


@dataclass(frozen=True, slots=True, kw_only=True)
class Pose:
    """Aircraft pose per lane: ENU position [m], course clockwise from north [rad], roll
    positive right wing down [rad]. Each array has shape (L,)."""

    x_m: FloatArray
    y_m: FloatArray
    z_m: FloatArray
    heading_rad: FloatArray
    roll_rad: FloatArray


@dataclass(frozen=True, slots=True, kw_only=True)
class FieldLanes:
    """Per-lane constants of the field, shaped (L, n) for nodes and (L, 1) for radio scalars."""

    node_x_m: FloatArray
    node_y_m: FloatArray
    node_z_m: FloatArray
    dipole_x: FloatArray
    dipole_y: FloatArray
    dipole_z: FloatArray
    req_bits: FloatArray
    path_loss_exp: FloatArray
    d0_m: FloatArray
    p_max_w: FloatArray
    noise_w: FloatArray
    duty: FloatArray
    bandwidth_hz: FloatArray
    source_xyz_m: FloatArray
    """(L, K, 3) point noise sources, zero-power padded; K = 0 when no lane has any."""
    source_p_w: FloatArray
    p_target_frac: FloatArray
    rt_db: FloatArray
    """R_T with −inf replaced by −1e300 so that φ·(R_T − s) stays a number (φ = 0 is allowed)."""
    sigma_frac: FloatArray
    phi_per_db: FloatArray
    learning: BoolArray
    """(L, 1): LEARNING service rule (else REFERENCE)."""
    d_max_m: FloatArray
    """(L,) soft range d_max [m]."""
    dt_s: float
    any_random: bool
    """Some lane has σ > 0 somewhere: the sampler must run."""
    truncated_score: BoolArray
    """(L,): the lane's nodes report the exact truncated-normal score (else eq. 14 as printed)."""
    sigmoid_noise: BoolArray
    """(L,): the lane's nodes scale the exploration std by the sigmoid too (σ·g)."""
    node_ids: IntArray


@dataclass(frozen=True, slots=True, kw_only=True)
class FieldState:
    """Field state per lane. Arrays are never mutated: each step returns new ones."""

    lanes: FieldLanes
    remaining_bits: FloatArray
    energy_j: FloatArray
    elig_p_target: FloatArray
    elig_rt: FloatArray
    failsafe: BoolArray
    uniforms: FloatArray
    """(L, UNIFORM_BLOCK) current block; column ``k % UNIFORM_BLOCK`` is step k's draw."""
    k: int
    """Steps taken so far (shared by all lanes)."""
    served_node: IntArray
    """Node served during the last step, −1 = none."""
    power_w: FloatArray
    """Transmit power during the last step [W] (before the completion fraction)."""
    probe_snr: FloatArray
    """(L, n) linear probe SNR of every node at P_max at the last step's pose [-]."""

    @property
    def probe_snr_db(self) -> FloatArray:
        """(L, n) probe SNR of every node at the last step's pose [dB] (floored at −300 dB)."""
        return radio.snr_db(self.probe_snr)

    @property
    def delivered_bits(self) -> FloatArray:
        """(L, n) data delivered so far [bit]; exactly req once a node completes."""
        return self.lanes.req_bits - self.remaining_bits

    @property
    def node_done(self) -> BoolArray:
        """(L, n) nodes whose data are all in."""
        return self.remaining_bits <= 0.0


def _col(values: Sequence[float]) -> FloatArray:
    return np.asarray(values, dtype=np.float64)[:, None]


def _sources(worlds: Sequence[World]) -> tuple[FloatArray, FloatArray]:
    k = max(len(w.noise_sources) for w in worlds)
    xyz = np.zeros((len(worlds), k, 3))
    p_w = np.zeros((len(worlds), k))
    for i, w in enumerate(worlds):
        for j, s in enumerate(w.noise_sources):
            xyz[i, j] = s.position_m
            p_w[i, j] = s.power_w
    return xyz, p_w


def _policy(plans: Sequence[object], name: str, n: int) -> FloatArray:
    try:
        # One conversion for the usual (n,) arrays; anything else takes the per-plan path.
        packed = np.array([getattr(p, name) for p in plans], dtype=np.float64)
    except (TypeError, ValueError):
        packed = None
    if packed is not None and packed.shape == (len(plans), n):
        return packed
    rows = [np.asarray(getattr(p, name), dtype=np.float64).reshape(-1) for p in plans]
    if any(r.shape != (n,) for r in rows):
        raise ValueError(f"TourPlan.{name}: expected {n} values per plan (one per world node)")
    return np.stack(rows)


def field_lanes(
    worlds: Sequence[World],
    plans: Sequence[object],
    *,
    learning: Sequence[bool],
    d_max_m: Sequence[float],
) -> FieldLanes:
    """Pack worlds and power policies into per-lane arrays (all worlds need the same node count).

    ``plans`` are objects with ``p_target_frac, rt_db, sigma_frac, phi_per_db`` of shape (n,).
    """
    n = len(worlds[0].nodes)
    if n == 0 or any(len(w.nodes) != n for w in worlds):
        raise ValueError("every world of a batch needs the same, non-zero number of nodes")
    dts = {w.aircraft.dt_s for w in worlds}
    if len(dts) != 1:
        raise ValueError(f"every world of a batch needs the same dt_s, got {sorted(dts)}")
    pos = np.array([[nd.position_m for nd in w.nodes] for w in worlds], dtype=np.float64)
    dip = np.array([[nd.dipole for nd in w.nodes] for w in worlds], dtype=np.float64)
    dip = dip / np.linalg.norm(dip, axis=-1, keepdims=True)
    src_xyz, src_p = _sources(worlds)
    sigma = _policy(plans, "sigma_frac", n)
    p_target = _policy(plans, "p_target_frac", n)
    rt, phi = _policy(plans, "rt_db", n), _policy(plans, "phi_per_db", n)
    if not np.all((sigma >= 0.0) & np.isfinite(sigma)):
        raise ValueError("TourPlan.sigma_frac must be finite and >= 0")
    if not np.all((p_target >= 0.0) & (p_target <= 1.0)):
        raise ValueError("TourPlan.p_target_frac must lie in [0, 1]")
    if np.any(np.isnan(rt)) or not np.all(np.isfinite(phi)):
        raise ValueError("TourPlan.rt_db must not be NaN and phi_per_db must be finite")
    return FieldLanes(
        node_x_m=pos[..., 0],
        node_y_m=pos[..., 1],
        node_z_m=np.zeros_like(pos[..., 0]),
        dipole_x=dip[..., 0],
        dipole_y=dip[..., 1],
        dipole_z=dip[..., 2],
        req_bits=np.array([[nd.req_bits for nd in w.nodes] for w in worlds], dtype=np.float64),
        path_loss_exp=_col([w.radio.path_loss_exp for w in worlds]),
        d0_m=_col([w.radio.d0_m for w in worlds]),
        p_max_w=_col([w.radio.p_max_w for w in worlds]),
        noise_w=_col([w.radio.noise_w for w in worlds]),
        duty=_col([w.radio.interference_duty for w in worlds]),
        bandwidth_hz=_col([w.radio.bandwidth_hz for w in worlds]),
        source_xyz_m=src_xyz,
        source_p_w=src_p,
        p_target_frac=p_target,
        rt_db=np.maximum(rt, -1e300),
        sigma_frac=sigma,
        phi_per_db=phi,
        learning=np.asarray(learning, dtype=bool)[:, None],
        d_max_m=np.asarray(d_max_m, dtype=np.float64),
        dt_s=float(dts.pop()),
        any_random=bool(np.any(sigma > 0.0)),
        truncated_score=np.array([w.radio.truncated_eligibility for w in worlds], dtype=bool),
        sigmoid_noise=np.array([w.radio.sigmoid_noise for w in worlds], dtype=bool),
        node_ids=np.arange(n, dtype=np.intp),
    )


def _draw_block(rngs: Sequence[np.random.Generator]) -> FloatArray:
    return np.stack([r.random(UNIFORM_BLOCK) for r in rngs])


def _check_rngs(rngs: Sequence[np.random.Generator], n_lanes: int) -> None:
    if len(rngs) != n_lanes:
        raise ValueError(f"need one rng per lane: {len(rngs)} rngs for {n_lanes} lanes")


def start_field(lanes: FieldLanes, *, rngs: Sequence[np.random.Generator]) -> FieldState:
    """Field state before the first step: all data outstanding, the first uniform block drawn
    from ``rngs`` (one per lane; pass the same ones to every :func:`step_field`)."""
    shape = lanes.req_bits.shape
    _check_rngs(rngs, shape[0])
    return FieldState(
        lanes=lanes,
        remaining_bits=lanes.req_bits.copy(),
        energy_j=np.zeros(shape),
        elig_p_target=np.zeros(shape),
        elig_rt=np.zeros(shape),
        failsafe=np.zeros(shape[0], dtype=bool),
        uniforms=_draw_block(rngs),
        k=0,
        served_node=np.full(shape[0], -1, dtype=np.intp),
        power_w=np.zeros(shape[0]),
        probe_snr=np.zeros(shape),
    )


def _source_noise_w(lanes: FieldLanes, pose: Pose) -> FloatArray | float:
    if lanes.source_p_w.shape[1] == 0:
        return 0.0
    d = lanes.source_xyz_m - np.stack([pose.x_m, pose.y_m, pose.z_m], axis=-1)[:, None, :]
    gain = radio.path_gain(
        np.sum(d * d, axis=-1), path_loss_exp=lanes.path_loss_exp, d0_m=lanes.d0_m
    )
    total_w: FloatArray = np.sum(lanes.source_p_w * gain, axis=-1, keepdims=True)
    return total_w


def _probe(lanes: FieldLanes, pose: Pose, has_data: BoolArray) -> FloatArray:
    axis = dorsal_axis(pose.heading_rad, pose.roll_rad)
    gain = radio.link_gain(
        (pose.x_m[:, None], pose.y_m[:, None], pose.z_m[:, None]),
        (axis[0][:, None], axis[1][:, None], axis[2][:, None]),
        (lanes.node_x_m, lanes.node_y_m, lanes.node_z_m),
        (lanes.dipole_x, lanes.dipole_y, lanes.dipole_z),
        path_loss_exp=lanes.path_loss_exp,
        d0_m=lanes.d0_m,
    )
    return radio.probe_snr(
        gain,
        has_data,
        p_max_w=lanes.p_max_w,
        noise_w=lanes.noise_w,
        interference_duty=lanes.duty,
        source_noise_w=_source_noise_w(lanes, pose),
    )


def _select(
    lanes: FieldLanes,
    snr: FloatArray,
    has_data: BoolArray,
    assigned: IntArray,
    on_circle: BoolArray,
    active: BoolArray | None,
) -> tuple[IntArray, BoolArray]:
    """Served node index (L,) (0 where nobody) and whether anybody is served (L,)."""
    opportunistic = lanes.learning[:, 0] & ~on_circle
    if snr.shape[1] == 1:
        # One node: the best and the assigned node are both index 0.
        idx = np.zeros(len(assigned), dtype=np.intp)
    else:
        best = np.argmax(np.where(has_data, snr, -1.0), axis=1)
        idx = np.where(opportunistic, best, np.maximum(assigned, 0))
    served = pick(has_data, idx) & (opportunistic | (assigned >= 0))
    return idx, served if active is None else served & active


def pick(values: npt.NDArray[_ScalarT], idx: IntArray) -> npt.NDArray[_ScalarT]:
    """values[l, idx[l]] per lane, as one flat take (no fancy 2-D indexing in the loop)."""
    n = values.shape[1]
    if n == 1:
        return values[:, 0]
    return values.ravel().take(np.arange(0, values.size, n) + idx)


def _power_and_eligibility(
    lanes: FieldLanes, idx: IntArray, s_db: FloatArray, uniform: FloatArray, failsafe: BoolArray
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Eq. (13) draw u [fraction of P_max] and eq. (14) terms, per lane for node ``idx``."""
    p_t = pick(lanes.p_target_frac, idx)
    phi = pick(lanes.phi_per_db, idx)
    z = np.minimum(phi * (pick(lanes.rt_db, idx) - s_db), EXP_CLIP)
    sig = 1.0 / (1.0 + np.exp(z))
    mean = p_t * sig
    if not lanes.any_random:
        u = np.minimum(np.maximum(mean, 0.0), 1.0)
        e_p = e_rt = np.zeros_like(u)
        return np.where(failsafe, 1.0, u), e_p, e_rt
    sigma = pick(lanes.sigma_frac, idx)
    scaled_noise = lanes.sigmoid_noise.any()
    sigma_frac = sigma
    if scaled_noise:
        # RadioSpec.sigmoid_noise: the std is σ·g (exactly σ in the other lanes).
        sigma = np.where(lanes.sigmoid_noise, sigma * sig, sigma)
    random = sigma > 0.0
    if random.all():
        # The masks below would select every element: skip them (same result, fewer calls).
        safe_sigma = sigma
        u = truncated_normal(mean, sigma, 0.0, 1.0, uniform)
    else:
        bounded = np.minimum(np.maximum(mean, 0.0), 1.0)
        safe_sigma = np.where(random, sigma, 1.0)
        u = np.where(random, truncated_normal(mean, safe_sigma, 0.0, 1.0, uniform), bounded)
    # Eq. (14)'s score; the sigmoid_noise lanes get theirs below (σ·g may be ~1e-305: their
    # (u − m)/(σg)² is not evaluated, the lane takes σ = 1 here and is overwritten).
    score_sigma = np.where(lanes.sigmoid_noise, 1.0, safe_sigma) if scaled_noise else safe_sigma
    if random.all():
        scaled = (u - mean) / np.square(score_sigma)
    else:
        scaled = np.where(random, (u - mean) / np.square(score_sigma), 0.0)
    if lanes.truncated_score.any():
        exact = truncated_normal_mean_score(mean, score_sigma, 0.0, 1.0, u)
        scaled = np.where(lanes.truncated_score & random, exact, scaled)
    if failsafe.any():
        scaled = np.where(failsafe, 0.0, scaled)
    e_p = scaled * sig
    e_rt = -p_t * phi * sig * (1.0 - sig) * scaled
    if scaled_noise:
        e_p, e_rt = _scaled_noise_scores(
            lanes, p_t, phi, sig, mean, sigma_frac, safe_sigma, u, random & ~failsafe, e_p, e_rt
        )
    return (np.where(failsafe, 1.0, u) if failsafe.any() else u), e_p, e_rt


def _scaled_noise_scores(
    lanes: FieldLanes,
    p_t: FloatArray,
    phi: FloatArray,
    sig: FloatArray,
    mean: FloatArray,
    sigma_frac: FloatArray,
    sd: FloatArray,
    u: FloatArray,
    scored: BoolArray,
    e_p: FloatArray,
    e_rt: FloatArray,
) -> tuple[FloatArray, FloatArray]:
    """The eligibility of the ``sigmoid_noise`` lanes (the others keep ``e_p``, ``e_rt``).

    The node draws u ~ N(m, s) on [0, 1] with m = P_target·g, s = σ·g. With a/s and b/s the
    scores of m and s (`truncated_normal_scores`, eq. 14 as printed without the truncation
    terms): ∂log p/∂P_target = g·a/s = a/σ and ∂log p/∂R_T = (P_target·a + σ·b)/s · ∂g/∂R_T,
    ∂g/∂R_T = −φ·g·(1 − g), i.e. −φ·(1 − g)·(P_target·a + σ·b)/σ: it does not vanish at
    P_target = 0, nor below the threshold (g → 0), only where g → 1. ``scored``: σ > 0 and no
    failsafe (else 0, as eq. 14).
    """
    a, b = truncated_normal_scores(mean, sd, 0.0, 1.0, u, truncated=lanes.truncated_score)
    safe_sigma = np.where(scored, sigma_frac, 1.0)
    new_p = np.where(scored, a / safe_sigma, 0.0)
    new_rt = np.where(scored, -phi * (1.0 - sig) * (p_t * a + sigma_frac * b) / safe_sigma, 0.0)
    return np.where(lanes.sigmoid_noise, new_p, e_p), np.where(lanes.sigmoid_noise, new_rt, e_rt)


def step_field(
    state: FieldState,
    pose: Pose,
    *,
    rngs: Sequence[np.random.Generator],
    assigned_node: IntArray,
    on_circle: BoolArray,
    flown_m: FloatArray,
    active: BoolArray | None = None,
) -> FieldState:
    """Advance the field of every lane by one Δt (module docstring for the order).

    Parameters
    ----------
    state : FieldState
        From :func:`start_field` or the previous call.
    pose : Pose
        Aircraft pose during this step, arrays of shape (L,).
    rngs : sequence of Generator, length L
        The lanes' generators, the same as given to :func:`start_field` (a new uniform block is
        drawn from them every ``UNIFORM_BLOCK`` steps).
    assigned_node : ndarray of int, shape (L,)
        Node assigned to the current loiter (index into the world's nodes); −1 on the leg to c.
    on_circle : ndarray of bool, shape (L,)
        The aircraft has reached the current loiter's circle.
    flown_m : ndarray, shape (L,)
        Path length flown so far, including this step [m] (failsafe test d > d_max).
    active : ndarray of bool, shape (L,), optional
        Lanes to serve; finished lanes (False) exchange nothing. Default (None) all.

    Returns
    -------
    FieldState
        The new state; ``served_node``, ``power_w`` and ``probe_snr`` describe this step.
    """
    lanes = state.lanes
    _check_rngs(rngs, len(state.failsafe))
    col = state.k % UNIFORM_BLOCK
    uniforms = state.uniforms if col or state.k == 0 else _draw_block(rngs)
    has_data = state.remaining_bits > 0.0
    snr = _probe(lanes, pose, has_data)
    idx, served = _select(lanes, snr, has_data, assigned_node, on_circle, active)
    beyond = flown_m > lanes.d_max_m
    failsafe = state.failsafe | (beyond if active is None else active & beyond)
    if served.any():
        ex = _exchange(state, idx, served, snr, uniforms[:, col], failsafe)
        served_node = idx if served.all() else np.where(served, idx, -1)
    else:
        # Nobody talks (every tour's leg to c): no draw is used, nothing changes but time.
        ex = _Exchange(
            remaining_bits=state.remaining_bits,
            energy_j=state.energy_j,
            elig_p_target=state.elig_p_target,
            elig_rt=state.elig_rt,
            power_w=np.zeros(len(idx)),
        )
        served_node = np.full(len(idx), -1, dtype=np.intp)
    return FieldState(
        lanes=lanes,
        remaining_bits=ex.remaining_bits,
        energy_j=ex.energy_j,
        elig_p_target=ex.elig_p_target,
        elig_rt=ex.elig_rt,
        failsafe=failsafe,
        uniforms=uniforms,
        k=state.k + 1,
        served_node=served_node,
        power_w=ex.power_w,
        probe_snr=snr,
    )


class _Exchange(NamedTuple):
    """What one step's data exchange leaves behind (arrays as in ``FieldState``)."""

    remaining_bits: FloatArray
    energy_j: FloatArray
    elig_p_target: FloatArray
    elig_rt: FloatArray
    power_w: FloatArray


def _exchange(
    state: FieldState,
    idx: IntArray,
    served: BoolArray,
    snr: FloatArray,
    uniform: FloatArray,
    failsafe: BoolArray,
) -> _Exchange:
    """Steps 3-4 for the lanes that serve node ``idx`` (at least one lane does)."""
    lanes = state.lanes
    everyone = served.all()
    snr_served = pick(snr, idx)
    u, e_p, e_rt = _power_and_eligibility(lanes, idx, radio.snr_db(snr_served), uniform, failsafe)
    if not everyone:
        u = np.where(served, u, 0.0)
    bits = radio.shannon_rate_bps(u * snr_served, bandwidth_hz=lanes.bandwidth_hz[:, 0])
    bits = bits * lanes.dt_s
    need = pick(state.remaining_bits, idx)
    complete = bits >= need if everyone else served & (bits >= need)
    frac = np.where(complete, need / np.where(complete, bits, 1.0), 1.0)
    power_w = u * lanes.p_max_w[:, 0]
    left = np.where(complete[:, None], 0.0, state.remaining_bits - bits[:, None])
    charged = (power_w * lanes.dt_s * frac)[:, None]
    if everyone and lanes.node_ids.size == 1:
        # Every (lane, node) cell exchanged data: the masks below would select them all.
        return _Exchange(
            remaining_bits=left,
            energy_j=state.energy_j + charged,
            elig_p_target=state.elig_p_target + e_p[:, None],
            elig_rt=state.elig_rt + e_rt[:, None],
            power_w=power_w,
        )
    sel = (idx[:, None] == lanes.node_ids) & served[:, None]
    return _Exchange(
        remaining_bits=np.where(sel, left, state.remaining_bits),
        energy_j=state.energy_j + np.where(sel, charged, 0.0),
        elig_p_target=state.elig_p_target + np.where(sel, e_p[:, None], 0.0),
        elig_rt=state.elig_rt + np.where(sel, e_rt[:, None], 0.0),
        power_w=power_w,
    )
