"""``fly_tours`` compiled with numba: whole tours lane by lane, the same model as the numpy path.

Why: the numpy path (``tour.step_tours`` + ``field.step_field``) pays numpy's per-call overhead
on every step, ~0.28 ms per step at the lab's 125 lanes, and its per-element cost (~2 µs per
lane-step) cannot reach the lab's paper-scale target. Here one compiled call flies every lane to
its end, one after the other, with scalar arithmetic.

Shape: :func:`_fly_kernel` takes the generators (their ``next_double`` and state addresses), four
NamedTuples, :class:`TourArgs` (the packed ``tour.TourLanes``), :class:`FieldArgs`
(``field.FieldLanes``), :class:`ModelConstants` and :class:`SamplingTables` (what the model
modules export), and the step cap, and returns a :class:`FlownLanes`. Per lane it runs the steps
of ``tour.py``'s docstring, one jitted helper each: 1 :func:`_command`, 2 :func:`_advance`, 3 the
hard limit and 4 arrival (a few comparisons, with :func:`_target`), 5 the field, as the steps of
``field.py``'s docstring (:func:`_probe`, :func:`_select`, :func:`_draw`, :func:`_exchange`),
6 the release.

The helpers are scalar transcriptions of ``guidance``, ``kinematics``, ``radio``,
``field.step_field`` and the ``sampling`` truncated normal (the same erfcx table, Acklam start and
Halley step), in the same order of floating-point operations where that order is visible. The
numpy path stays the reference: the two agree to ~1e-12 relative (numpy's SIMD transcendentals
and libm differ in the last bits), and exactly in every integer and boolean
(tests/unit/sitl_sim/core/test_core_compiled.py).

Values a step hands the next one instead of computing them again (the same floats from the
same inputs, so the same numbers): sin and cos of the heading (``_advance`` → the next step's
guidance and this step's probe), the distance to a target that did not change (arrival → the
next step's approach), the roll and its sine and cosine while the turn command repeats
(``_roll``: on a circle, on a straight leg), and the truncated normal's bounds while α and β
repeat (``_draw``: the sigmoid saturates at R_T far below the probe SNR). A Reference or
Half-power lane (R_T = −∞) takes no logarithm of the SNR for its sigmoid.

Randomness: the generators are arguments (their bit generators' ``next_double`` and state
addresses), never state. Lane i consumes its uniforms exactly as the numpy path does, in blocks
of ``UNIFORM_BLOCK`` read through the bit generator's ctypes ``next_double``, which is what
``Generator.random`` itself calls. A block is drawn at the start and at every step k > 0 with
k % UNIFORM_BLOCK == 0, so lane i's generator ends where a one-lane numpy ``fly_tours`` leaves it
(a multi-lane numpy batch refills blocks for lanes that already finished; nothing reads those).
The generators are advanced without taking their locks: do not share one across threads while a
batch flies.

Model constants (guard margins, the exponent clip, the dB floor, UNIFORM_BLOCK, the erfcx and
Acklam tables) are passed to the kernel in :data:`MODEL_CONSTANTS` and :data:`SAMPLING_TABLES`,
never frozen into it as globals: numba's on-disk cache is keyed on this file only, so a constant
changed in another module must not leave a stale kernel behind.

Cache: ``cache=True`` writes the compiled kernel next to this file (``__pycache__``) or in the
user cache directory. When neither is writable (a read-only install without a home), numba
refuses to cache at decoration time; we then cache under the system temp directory, and compile
in memory if even that fails.
"""

from __future__ import annotations

import math
import os
import tempfile
from collections.abc import Callable, Sequence
from typing import Any, NamedTuple

import numba
import numpy as np
import numpy.typing as npt

from sitl_sim.core import field as _field
from sitl_sim.core import guidance as _guidance
from sitl_sim.core import radio as _radio
from sitl_sim.core import sampling as _sampling
from sitl_sim.core import tour as _tour
from sitl_sim.core.spec import World

__all__ = [
    "MODEL_CONSTANTS",
    "SAMPLING_TABLES",
    "FieldArgs",
    "FlownLanes",
    "ModelConstants",
    "SamplingTables",
    "TourArgs",
    "fly_lanes",
    "warm",
]

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.intp]
BoolArray = npt.NDArray[np.bool_]


def _jit(fn: Callable[..., Any], **options: Any) -> Any:
    """``numba.njit(cache=True)`` with the read-only-install fallbacks of the module docstring."""
    try:
        return numba.njit(cache=True, error_model="numpy", **options)(fn)
    except RuntimeError:
        # "cannot cache function ...: no locator available": no writable in-tree or user cache.
        pass
    # numba.config's options are module attributes set at import (untyped to mypy).
    numba.config.CACHE_DIR = os.path.join(  # type: ignore[attr-defined]
        tempfile.gettempdir(), f"ferry-numba-{os.getuid()}"
    )
    try:
        return numba.njit(cache=True, error_model="numpy", **options)(fn)
    except RuntimeError:
        return numba.njit(error_model="numpy", **options)(fn)


def _njit(fn: Callable[..., Any]) -> Any:
    return _jit(fn)


def _inline(fn: Callable[..., Any]) -> Any:
    """A per-step helper, inlined by numba into the kernel's step loop (see the note above
    :func:`_command`)."""
    return _jit(fn, inline="always")


class ModelConstants(NamedTuple):
    """The model's scalar constants, as the numpy modules export them."""

    guard_enter_frac: float
    """``guidance.GUARD_ENTER_FRAC`` [-]."""
    guard_leave_frac: float
    """``guidance.GUARD_LEAVE_FRAC`` [-]."""
    exp_clip: float
    """``field.EXP_CLIP``: bound on the sigmoid's exponent [-]."""
    uniform_block: int
    """``field.UNIFORM_BLOCK``: uniforms a lane draws at once [-]."""
    db_floor: float
    """``radio.DB_FLOOR_LINEAR``: linear SNR floor before taking dB [-]."""
    erfcx_x_max: float
    erfcx_width: float
    erfcx_pieces: int
    ppf_p_low: float
    sqrt_2pi: float
    neg_inv_sqrt2: float
    inv_sqrt_2pi: float


class SamplingTables(NamedTuple):
    """``sampling.py``'s tables, as it evaluates them."""

    erfcx_coef_t: FloatArray
    """``sampling.ERFCX_COEF_T``, (degree+1, pieces)."""
    acklam_a: FloatArray
    acklam_b: FloatArray
    """``sampling.ACKLAM_B`` with the trailing 1 that sampling.py evaluates it with."""
    acklam_c: FloatArray
    acklam_d: FloatArray
    """``sampling.ACKLAM_D`` with its trailing 1."""


MODEL_CONSTANTS = ModelConstants(
    guard_enter_frac=_guidance.GUARD_ENTER_FRAC,
    guard_leave_frac=_guidance.GUARD_LEAVE_FRAC,
    exp_clip=_field.EXP_CLIP,
    uniform_block=_field.UNIFORM_BLOCK,
    db_floor=_radio.DB_FLOOR_LINEAR,
    erfcx_x_max=_sampling.ERFCX_X_MAX,
    erfcx_width=_sampling.ERFCX_WIDTH,
    erfcx_pieces=_sampling.ERFCX_PIECES,
    ppf_p_low=_sampling.PPF_P_LOW,
    sqrt_2pi=math.sqrt(2.0 * math.pi),
    neg_inv_sqrt2=-1.0 / math.sqrt(2.0),
    inv_sqrt_2pi=1.0 / math.sqrt(2.0 * math.pi),
)
"""The kernel's scalar constants, read from the numpy modules at import."""
SAMPLING_TABLES = SamplingTables(
    erfcx_coef_t=np.ascontiguousarray(_sampling.ERFCX_COEF_T),
    acklam_a=np.array(_sampling.ACKLAM_A),
    acklam_b=np.array((*_sampling.ACKLAM_B, 1.0)),
    acklam_c=np.array(_sampling.ACKLAM_C),
    acklam_d=np.array((*_sampling.ACKLAM_D, 1.0)),
)
"""The kernel's tables, read from sampling.py at import."""


class TourArgs(NamedTuple):
    """``tour.TourLanes`` (and the start points a) as the kernel reads it; (L,) or (L, M)."""

    start_x: FloatArray
    start_y: FloatArray
    wp_x: FloatArray
    wp_y: FloatArray
    wp_node: IntArray
    n_legs: IntArray
    end_x: FloatArray
    end_y: FloatArray
    speed: FloatArray
    omega: FloatArray
    radius: FloatArray
    direction: FloatArray
    acceptance: FloatArray
    arrival: FloatArray
    altitude: FloatArray
    d_hardmax: FloatArray


class FieldArgs(NamedTuple):
    """``field.FieldLanes`` as the kernel reads it: (L, n) per node, (L, 1) per radio."""

    node_x: FloatArray
    node_y: FloatArray
    node_z: FloatArray
    dip_x: FloatArray
    dip_y: FloatArray
    dip_z: FloatArray
    req: FloatArray
    ple: FloatArray
    d0: FloatArray
    p_max: FloatArray
    noise: FloatArray
    duty: FloatArray
    bandwidth: FloatArray
    src_xyz: FloatArray
    src_p: FloatArray
    p_target: FloatArray
    rt: FloatArray
    sigma: FloatArray
    phi: FloatArray
    learning: BoolArray
    d_max: FloatArray
    truncated_score: BoolArray
    sigmoid_noise: BoolArray
    dt: float


class FlownLanes(NamedTuple):
    """What the kernel returns: per lane (leading axis L), as ``batch.TourBatch`` spells it."""

    length_m: FloatArray
    steps: IntArray
    duration_s: FloatArray
    energy_j: FloatArray
    """(L, n) [J]."""
    delivered_bits: FloatArray
    """(L, n) [bit]."""
    eligibility: FloatArray
    """(L, n, 2) eq. (14) sums w.r.t. [P_target, R_T]."""
    failsafe: BoolArray
    aborted: BoolArray
    """Hard limit exceeded, or c not reached within the step cap."""
    reached_end: BoolArray
    log_offsets: IntArray
    """(L + 1,) lane i is rows ``log_offsets[i]:log_offsets[i+1]`` of ``log``."""
    log: FloatArray
    """One row per step (empty unless recorded), the values after it: x, y, heading, roll,
    power, served node (−1 none), then the n probe SNRs [dB]. One array rather than several: the
    log's growth code costs compile time."""
    dt_s: float


class _Lane(NamedTuple):
    """One lane's scalar constants (``TourArgs``/``FieldArgs`` row i), read once per lane."""

    speed: float
    omega: float
    radius: float
    direction: float
    acceptance: float
    arrival: float
    altitude: float
    d_hardmax: float
    end_x: float
    end_y: float
    n_legs: int
    ple: float
    d0_sq: float
    p_max: float
    noise: float
    duty: float
    bandwidth: float
    learning: bool
    d_max: float
    truncated_score: bool
    sigmoid_noise: bool
    dt: float


@_njit
def _lane(i: int, ta: TourArgs, fa: FieldArgs) -> _Lane:
    return _Lane(
        speed=ta.speed[i],
        omega=ta.omega[i],
        radius=ta.radius[i],
        direction=ta.direction[i],
        acceptance=ta.acceptance[i],
        arrival=ta.arrival[i],
        altitude=ta.altitude[i],
        d_hardmax=ta.d_hardmax[i],
        end_x=ta.end_x[i],
        end_y=ta.end_y[i],
        n_legs=ta.n_legs[i],
        ple=fa.ple[i, 0],
        d0_sq=fa.d0[i, 0] * fa.d0[i, 0],
        p_max=fa.p_max[i, 0],
        noise=fa.noise[i, 0],
        duty=fa.duty[i, 0],
        bandwidth=fa.bandwidth[i, 0],
        learning=fa.learning[i, 0],
        d_max=fa.d_max[i],
        truncated_score=fa.truncated_score[i],
        sigmoid_noise=fa.sigmoid_noise[i],
        dt=fa.dt,
    )


# -- sampling.py, scalar -------------------------------------------------------------------------
@_njit
def _erfc_nonneg(ax: float, c: ModelConstants, coef_t: FloatArray) -> float:
    # NaN and the underflow region (erfc < 6e-296) both read 0, as in sampling.py.
    if not ax < c.erfcx_x_max:
        return 0.0
    scaled = ax * (1.0 / c.erfcx_width)
    idx = min(int(scaled), c.erfcx_pieces - 1)
    t = scaled - idx
    t *= 2.0
    t -= 1.0
    acc = coef_t[0, idx] * t
    acc += coef_t[1, idx]
    for j in range(2, coef_t.shape[0]):
        acc *= t
        acc += coef_t[j, idx]
    return float(acc * math.exp(-(ax * ax)))


@_njit
def _norm_cdf(x: float, c: ModelConstants, coef_t: FloatArray) -> float:
    a = x * c.neg_inv_sqrt2
    e: float = _erfc_nonneg(abs(a), c, coef_t)
    return 0.5 * (2.0 - e if a < 0.0 else e)


@_njit
def _poly(coefs: FloatArray, x: float) -> float:
    acc = coefs[0] * x
    acc += coefs[1]
    for j in range(2, coefs.shape[0]):
        acc *= x
        acc += coefs[j]
    return float(acc)


@_njit
def _norm_ppf(p: float, c: ModelConstants, tables: SamplingTables) -> float:
    if p <= 0.0:
        return -math.inf
    if p >= 1.0:
        return math.inf
    upper = p > 0.5
    lp = min(max(1.0 - p if upper else p, 1e-300), 0.5)
    q = lp - 0.5
    r = q * q
    x: float = q * _poly(tables.acklam_a, r) / _poly(tables.acklam_b, r)
    if lp < c.ppf_p_low:
        s = math.sqrt(-2.0 * math.log(lp))
        x = _poly(tables.acklam_c, s) / _poly(tables.acklam_d, s)
    # One Halley step on the accurate lower-tail CDF, as sampling._ppf_lower.
    e = _norm_cdf(x, c, tables.erfcx_coef_t) - lp
    u = e * c.sqrt_2pi * math.exp(0.5 * min(x * x, 1400.0))
    if x > -36.0:
        x = x - u / (1.0 + 0.5 * x * u)
    return -x if upper else x


@_njit
def _wrap(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


# -- tour.py's steps 1 and 2 ----------------------------------------------------------------------
# The per-step helpers take scalars, the lane's scalar _Lane and plain arrays, never the
# NamedTuples of arrays, and numba inlines them: it reference-counts every array read out of a
# tuple inside a loop and every array argument of a call (numba issue #2166). Measured at 125
# single-node lanes: helpers reading FieldArgs 2.3x slower than the one-function kernel; plain
# arrays, not inlined, ~1.2x; inlined, within ~5%.
@_inline
def _command(
    x: float,
    y: float,
    h: float,
    sin_cos_h: tuple[float, float],
    target: tuple[float, float, int],
    dist: float,
    on_circle: bool,
    guard: bool,
    ln: _Lane,
    c: ModelConstants,
) -> tuple[float, bool]:
    """Step 1: the turn-rate command [rad/s] and the end-point guard (``guidance.py``).
    ``sin_cos_h`` = (sin h, cos h); ``dist`` = hypot(tx − x, ty − y) when known, else NaN."""
    tx, ty, node = target
    r_turn, om, dt = ln.radius, ln.omega, ln.dt
    if node < 0:
        # goto_turn_rate_rps: straight while c lies inside the turn circle (hysteresis).
        bearing = math.atan2(tx - x, ty - y)
        error = _wrap(bearing - h)
        side = 1.0 if error >= 0.0 else -1.0
        ox = x + side * r_turn * sin_cos_h[1]
        oy = y - side * r_turn * sin_cos_h[0]
        gap = math.hypot(tx - ox, ty - oy)
        if guard:
            guard = gap < r_turn * (1.0 + c.guard_leave_frac)
        else:
            guard = gap < r_turn * (1.0 + c.guard_enter_frac)
        return (0.0 if guard else min(max(error / dt, -om), om)), guard
    if on_circle:
        return ln.direction * om, guard
    # loiter_approach_turn_rate_rps: toward the tangent point of the loiter circle.
    if dist != dist:
        dist = math.hypot(tx - x, ty - y)
    offset = math.asin(min(r_turn / max(dist, 1e-12), 1.0))
    desired = math.atan2(tx - x, ty - y) - ln.direction * offset
    return min(max(_wrap(desired - h) / dt, -om), om), guard


@_inline
def _advance(
    x: float, y: float, h: float, turn: float, ln: _Lane
) -> tuple[float, float, float, tuple[float, float]]:
    """Step 2 (``kinematics.advance``): new x, y, heading and (sin, cos) of it."""
    h = _wrap(h + turn * ln.dt)
    step_m = ln.speed * ln.dt
    sin_h, cos_h = math.sin(h), math.cos(h)
    x = x + step_m * sin_h
    y = y + step_m * cos_h
    return x, y, h, (sin_h, cos_h)


@_inline
def _roll(
    turn: float, last: tuple[float, float, float, float]
) -> tuple[float, float, float, float]:
    """``kinematics.roll_rad`` of the command as (turn, roll, sin roll, cos roll): ``last``
    again when the command is the same float, sign of zero included (on a circle, on a
    straight leg), so the same numbers without the three transcendentals."""
    if turn == last[0] and math.copysign(1.0, turn) == math.copysign(1.0, last[0]):
        return last
    roll = (0.5 * math.pi) * math.tanh(2.0 * turn)
    return turn, roll, math.sin(roll), math.cos(roll)


@_inline
def _target(
    i: int, leg: int, ln: _Lane, wp_x: FloatArray, wp_y: FloatArray, wp_node: IntArray
) -> tuple[float, float, int]:
    """The current leg's target point and its node (−1: the leg to c), ``tour._targets``."""
    if leg >= ln.n_legs:
        return ln.end_x, ln.end_y, -1
    return wp_x[i, leg], wp_y[i, leg], wp_node[i, leg]


# -- tour.py's step 5: field.py's steps -----------------------------------------------------------
@_inline
def _probe(
    i: int,
    pose: tuple[float, float, float, float, float, float, float],
    ln: _Lane,
    node_xyz: FloatArray,
    dipole_xyz: FloatArray,
    src_xyz: FloatArray,
    src_p: FloatArray,
    remaining: FloatArray,
    snr: FloatArray,
    has: BoolArray,
) -> None:
    """Field step 1: every node's linear probe SNR at P_max into ``snr`` (eqs. 1-3); ``has``
    marks the nodes that still hold data (the interferers). ``node_xyz``, ``dipole_xyz``: the
    (3, L, n) stacks of ``FieldArgs``' coordinates. ``pose`` = (x, y, z, sin h, cos h,
    sin roll, cos roll)."""
    x, y, z, sin_h, cos_h, s, az = pose
    n = snr.shape[0]
    eps, d0sq = ln.ple, ln.d0_sq
    ax = s * cos_h
    ay = -s * sin_h
    for j in range(n):
        has[j] = remaining[i, j] > 0.0
    src_w = 0.0
    for q in range(src_p.shape[1]):
        sx = src_xyz[i, q, 0] - x
        sy = src_xyz[i, q, 1] - y
        sz = src_xyz[i, q, 2] - z
        sd = sx * sx + sy * sy + sz * sz
        src_w += src_p[i, q] * (max(sd, d0sq) / d0sq) ** (-0.5 * eps)
    talking = 0.0
    for j in range(n):
        dx = node_xyz[0, i, j] - x
        dy = node_xyz[1, i, j] - y
        dz = node_xyz[2, i, j] - z
        dsq = dx * dx + dy * dy + dz * dz
        dot = ax * dx + ay * dy + az * dz
        g_air = 1.0 - dot * dot / max(dsq, 1e-300)
        dot = dipole_xyz[0, i, j] * dx + dipole_xyz[1, i, j] * dy + dipole_xyz[2, i, j] * dz
        g_node = 1.0 - dot * dot / max(dsq, 1e-300)
        gain = g_air * g_node * (max(dsq, d0sq) / d0sq) ** (-0.5 * eps)
        snr[j] = ln.p_max * gain
        if has[j]:
            talking += snr[j]
    for j in range(n):
        others = 0.0
        if n > 1:
            others = talking - (snr[j] if has[j] else 0.0)
        snr[j] = snr[j] / (ln.noise + src_w + ln.duty * others)


@_inline
def _select(
    node: int, on_circle: bool, ln: _Lane, snr: FloatArray, has: BoolArray
) -> tuple[int, bool]:
    """Field step 2: the node index to serve and whether anybody is served (at most one)."""
    n = snr.shape[0]
    opportunistic = ln.learning and not on_circle
    if n == 1:
        idx = 0
    elif opportunistic:
        idx = 0
        best = -1.0 if not has[0] else snr[0]
        for j in range(1, n):
            val = snr[j] if has[j] else -1.0
            if val > best:
                idx, best = j, val
    else:
        idx = max(node, 0)
    return idx, bool(has[idx] and (opportunistic or node >= 0))


Bounds = tuple[float, float, float, float, float, float]
"""The truncated normal's α, β, Φ(α), Φ(β), φ(α), φ(β) (``_draw``'s memo)."""


@_inline
def _bounds(a: float, b: float, c: ModelConstants, tables: SamplingTables) -> Bounds:
    lo: float = _norm_cdf(a, c, tables.erfcx_coef_t)
    hi: float = _norm_cdf(b, c, tables.erfcx_coef_t)
    pdf_a = math.exp(-0.5 * a * a) * c.inv_sqrt_2pi
    pdf_b = math.exp(-0.5 * b * b) * c.inv_sqrt_2pi
    return a, b, lo, hi, pdf_a, pdf_b


@_inline
def _draw(
    policy: tuple[float, float, float, float],
    snr_s: float,
    uniform: float,
    failsafe: bool,
    memo: Bounds,
    ln: _Lane,
    c: ModelConstants,
    tables: SamplingTables,
) -> tuple[float, float, float, Bounds]:
    """Field step 3: the eq. (13) draw u [fraction of P_max] for the node's ``policy``
    (P_target, R_T, σ, φ) and the eq. (14) terms (∂/∂P_target, ∂/∂R_T); under the failsafe
    u = 1 and no eligibility. ``memo``: the bounds of the last draw, reused (the same floats)
    while α and β repeat, as they do while the sigmoid is saturated; returned updated."""
    p_t, rt, sg, ph = policy
    if rt == -math.inf and ph > 0.0 and snr_s == snr_s:
        # φ·(R_T − s_dB) is −∞ for every s_dB a non-NaN SNR gives: no need for the log.
        z = -math.inf
    else:
        s_db = 10.0 * math.log10(max(snr_s, c.db_floor))
        z = min(ph * (rt - s_db), c.exp_clip)
    sig = 1.0 / (1.0 + math.exp(z))
    mean = p_t * sig
    if sg > 0.0:
        # sampling.truncated_normal on [0, 1]: the standardised bounds, Φ there, the inverse;
        # the std is σ, or σ·g with the nodes' sigmoid_noise (field._scaled_noise_scores).
        sd = sg * sig if ln.sigmoid_noise else sg
        a = (0.0 - mean) / sd
        b = (1.0 - mean) / sd
        if not (a == memo[0] and b == memo[1]):
            memo = _bounds(a, b, c, tables)
        lo, hi, pdf_a, pdf_b = memo[2], memo[3], memo[4], memo[5]
        p = lo + uniform * (hi - lo)
        x: float = _norm_ppf(p, c, tables)
        u = min(max(mean + sd * x, 0.0), 1.0)
        if ln.sigmoid_noise:
            # Both scores chained through g: the mean P_target·g and the std σ·g.
            t = (u - mean) / sd
            d_mean = t
            d_sd = t * t - 1.0
            if ln.truncated_score:
                # sampling.truncated_normal_scores (φ(±∞)·(±∞) read as 0, as there).
                mass = max(hi - lo, 1e-300)
                a_pdf = a * pdf_a if pdf_a > 0.0 else 0.0
                b_pdf = b * pdf_b if pdf_b > 0.0 else 0.0
                d_mean = d_mean - (pdf_a - pdf_b) / mass
                d_sd = d_sd - (a_pdf - b_pdf) / mass
            if failsafe:
                return 1.0, 0.0, 0.0, memo
            e_p = d_mean / sg
            e_rt = -ph * (1.0 - sig) * (p_t * d_mean + sg * d_sd) / sg
            return u, e_p, e_rt, memo
        scaled = (u - mean) / (sg * sg)
        if ln.truncated_score:
            # sampling.truncated_normal_mean_score: minus (φ(α) − φ(β))/(σ·Z).
            scaled = scaled - (pdf_a - pdf_b) / (sg * max(hi - lo, 1e-300))
        if failsafe:
            scaled = 0.0
    else:
        u = min(max(mean, 0.0), 1.0)
        scaled = 0.0
    e_p = scaled * sig
    e_rt = -p_t * ph * sig * (1.0 - sig) * scaled
    if failsafe:
        u = 1.0
    return u, e_p, e_rt, memo


@_inline
def _exchange(
    i: int, idx: int, u: float, snr_s: float, ln: _Lane, remaining: FloatArray, energy: FloatArray
) -> float:
    """Field step 4: bits at eq. (4)'s rate for Δt; energy for the time the data needed; the
    transmit power [W]."""
    bits = ln.bandwidth * math.log2(1.0 + u * snr_s) * ln.dt
    need = remaining[i, idx]
    power = u * ln.p_max
    if bits >= need:
        energy[i, idx] += power * ln.dt * (need / bits)
        remaining[i, idx] = 0.0
    else:
        energy[i, idx] += power * ln.dt
        remaining[i, idx] = need - bits
    return power


# -- the tours ------------------------------------------------------------------------------------
@_njit
def _draw_block(next_double: Any, state: int, block: FloatArray) -> None:
    """The lane's next ``UNIFORM_BLOCK`` uniforms, as ``Generator.random`` draws them."""
    for b in range(block.shape[0]):
        block[b] = next_double(state)


@_njit
def _grown(log: FloatArray) -> FloatArray:
    """The trajectory log with twice the rows (a separate function: cheaper to compile)."""
    out = np.empty((2 * log.shape[0], log.shape[1]))
    out[: log.shape[0]] = log
    return out


@_inline
def _log_row(
    log: FloatArray,
    row: int,
    pose: tuple[float, float, float, float, float],
    power: float,
    served_node: int,
    snr: FloatArray,
    db_floor: float,
) -> None:
    x, y, _, h, roll = pose
    log[row, 0] = x
    log[row, 1] = y
    log[row, 2] = h
    log[row, 3] = roll
    log[row, 4] = power
    log[row, 5] = served_node
    for j in range(snr.shape[0]):
        log[row, 6 + j] = 10.0 * math.log10(max(snr[j], db_floor))


@_njit
def _fly_kernel(
    next_double: Any,
    rng_states: npt.NDArray[np.uint64],
    ta: TourArgs,
    fa: FieldArgs,
    c: ModelConstants,
    tables: SamplingTables,
    cap: int,
    record: bool,
) -> FlownLanes:
    """Fly every lane (``rng_states[i]`` is lane i's bit generator) for at most ``cap`` steps;
    the trajectory log only when ``record``."""
    n_lanes, n = fa.req.shape
    # The arrays the steps read, out of the NamedTuples once (see the note above _command).
    wp_x, wp_y, wp_node = ta.wp_x, ta.wp_y, ta.wp_node
    node_xyz = np.stack((fa.node_x, fa.node_y, fa.node_z))
    dipole_xyz = np.stack((fa.dip_x, fa.dip_y, fa.dip_z))
    src_xyz, src_p = fa.src_xyz, fa.src_p
    p_target, rt, sigma, phi = fa.p_target, fa.rt, fa.sigma, fa.phi
    length = np.zeros(n_lanes)
    steps_out = np.zeros(n_lanes, dtype=np.intp)
    duration = np.zeros(n_lanes)
    remaining = fa.req.copy()
    energy = np.zeros((n_lanes, n))
    elig = np.zeros((n_lanes, n, 2))
    failsafe_out = np.zeros(n_lanes, dtype=np.bool_)
    aborted_out = np.zeros(n_lanes, dtype=np.bool_)
    reached_out = np.zeros(n_lanes, dtype=np.bool_)
    block = np.empty(c.uniform_block)
    snr = np.empty(n)
    has = np.empty(n, dtype=np.bool_)
    offsets = np.zeros(n_lanes + 1, dtype=np.intp)
    log = np.empty((1024 if record else 0, 6 + n))
    rows = 0
    for i in range(n_lanes):
        state = rng_states[i]
        _draw_block(next_double, state, block)
        ln = _lane(i, ta, fa)
        # State at a (start_tours).
        x, y = ta.start_x[i], ta.start_y[i]
        leg = 0
        target = _target(i, leg, ln, wp_x, wp_y, wp_node)
        h = math.atan2(target[0] - x, target[1] - y)
        sin_cos_h = (math.sin(h), math.cos(h))
        # What a step can hand the next one (the same floats, not computed twice): the
        # distance to an unchanged target, the roll of an unchanged command, the draw's bounds.
        dist = math.nan
        attitude = (math.nan, 0.0, 0.0, 1.0)
        memo = (math.nan, math.nan, 0.0, 0.0, 0.0, 0.0)
        flown = 0.0
        on_circle = guard = aborted = reached = failsafe = False
        steps = 0
        for k in range(cap):
            if k > 0 and k % c.uniform_block == 0:
                _draw_block(next_double, state, block)
            # 1. Guidance. 2. Kinematics.
            turn, guard = _command(x, y, h, sin_cos_h, target, dist, on_circle, guard, ln, c)
            x, y, h, sin_cos_h = _advance(x, y, h, turn, ln)
            attitude = _roll(turn, attitude)
            roll = attitude[1]
            flown = flown + ln.speed * ln.dt
            # 3. Hard limit.
            if flown > ln.d_hardmax and not aborted:
                aborted = True
                leg = ln.n_legs
                on_circle = guard = False
                target = _target(i, leg, ln, wp_x, wp_y, wp_node)
            # 4. Arrival.
            tx, ty, node = target
            looping = node >= 0
            dist = math.hypot(tx - x, ty - y)
            if looping and dist <= ln.arrival:
                on_circle = True
            reached = (not looping) and dist <= ln.acceptance
            # 5. Field at the new pose (the failsafe latches once d > d_max).
            field_on_circle = on_circle and looping
            failsafe = failsafe or flown > ln.d_max
            pose = (x, y, ln.altitude, h, roll)
            probe_pose = (x, y, ln.altitude, sin_cos_h[0], sin_cos_h[1], attitude[2], attitude[3])
            _probe(i, probe_pose, ln, node_xyz, dipole_xyz, src_xyz, src_p, remaining, snr, has)
            idx, served = _select(node, field_on_circle, ln, snr, has)
            power, served_node = 0.0, -1
            if served:
                policy = (p_target[i, idx], rt[i, idx], sigma[i, idx], phi[i, idx])
                uniform = block[k % c.uniform_block]
                u, e_p, e_rt, memo = _draw(policy, snr[idx], uniform, failsafe, memo, ln, c, tables)
                power = _exchange(i, idx, u, snr[idx], ln, remaining, energy)
                elig[i, idx, 0] += e_p
                elig[i, idx, 1] += e_rt
                served_node = idx
            # 6. Release.
            if field_on_circle and remaining[i, max(node, 0)] <= 0.0:
                leg += 1
                on_circle = guard = False
                target = _target(i, leg, ln, wp_x, wp_y, wp_node)
                dist = math.nan
            steps += 1
            if record:
                if rows == log.shape[0]:
                    log = _grown(log)
                _log_row(log, rows, pose, power, served_node, snr, c.db_floor)
                rows += 1
            if reached:
                break
        length[i] = flown
        steps_out[i] = steps
        duration[i] = steps * fa.dt
        failsafe_out[i] = failsafe
        aborted_out[i] = aborted or not reached
        reached_out[i] = reached
        offsets[i + 1] = rows
    return FlownLanes(
        length_m=length,
        steps=steps_out,
        duration_s=duration,
        energy_j=energy,
        delivered_bits=fa.req - remaining,
        eligibility=elig,
        failsafe=failsafe_out,
        aborted=aborted_out,
        reached_end=reached_out,
        log_offsets=offsets,
        log=log[:rows].copy(),
        dt_s=fa.dt,
    )


def _c(a: npt.ArrayLike, dtype: type[np.generic] = np.float64) -> npt.NDArray[Any]:
    # One array layout and dtype per argument, so numba compiles (and caches) one specialisation.
    return np.ascontiguousarray(a, dtype=dtype)


def _tour_args(worlds: Sequence[World], ln: _tour.TourLanes) -> TourArgs:
    start = np.array([w.start_m for w in worlds], dtype=np.float64)
    return TourArgs(
        start_x=_c(start[:, 0]),
        start_y=_c(start[:, 1]),
        wp_x=_c(ln.wp_x_m),
        wp_y=_c(ln.wp_y_m),
        wp_node=_c(ln.wp_node, np.intp),
        n_legs=_c(ln.n_legs, np.intp),
        end_x=_c(ln.end_x_m),
        end_y=_c(ln.end_y_m),
        speed=_c(ln.speed_mps),
        omega=_c(ln.omega_rps),
        radius=_c(ln.radius_m),
        direction=_c(ln.direction),
        acceptance=_c(ln.acceptance_m),
        arrival=_c(ln.arrival_m),
        altitude=_c(ln.altitude_m),
        d_hardmax=_c(ln.d_hardmax_m),
    )


def _field_args(f: _field.FieldLanes) -> FieldArgs:
    return FieldArgs(
        node_x=_c(f.node_x_m),
        node_y=_c(f.node_y_m),
        node_z=_c(f.node_z_m),
        dip_x=_c(f.dipole_x),
        dip_y=_c(f.dipole_y),
        dip_z=_c(f.dipole_z),
        req=_c(f.req_bits),
        ple=_c(f.path_loss_exp),
        d0=_c(f.d0_m),
        p_max=_c(f.p_max_w),
        noise=_c(f.noise_w),
        duty=_c(f.duty),
        bandwidth=_c(f.bandwidth_hz),
        src_xyz=_c(f.source_xyz_m),
        src_p=_c(f.source_p_w),
        p_target=_c(f.p_target_frac),
        rt=_c(f.rt_db),
        sigma=_c(f.sigma_frac),
        phi=_c(f.phi_per_db),
        learning=_c(f.learning, np.bool_),
        d_max=_c(f.d_max_m),
        truncated_score=_c(f.truncated_score, np.bool_),
        sigmoid_noise=_c(f.sigmoid_noise, np.bool_),
        dt=float(f.dt_s),
    )


def fly_lanes(
    worlds: Sequence[World],
    plans: Sequence[_tour.TourPlan],
    rngs: Sequence[np.random.Generator],
    *,
    record: bool,
    cap: int,
) -> FlownLanes:
    """Fly L lanes with the kernel; ``batch.fly_tours`` wraps the result in a ``TourBatch``.

    ``rngs`` must all use one BitGenerator class (``batch.fly_tours`` checks); validation of
    worlds and plans is ``tour.start_tours``' own (the lanes are packed by the same code).
    """
    if not (len(worlds) == len(plans) == len(rngs)) or not worlds:
        raise ValueError("need equally many (>= 1) worlds, plans and rngs")
    ln = _tour.tour_lanes(worlds, plans)
    bit_generators = [r.bit_generator for r in rngs]
    next_double = bit_generators[0].ctypes.next_double
    states = np.array([bg.ctypes.state_address for bg in bit_generators], dtype=np.uint64)
    flown: FlownLanes = _fly_kernel(
        next_double,
        states,
        _tour_args(worlds, ln),
        _field_args(ln.field),
        MODEL_CONSTANTS,
        SAMPLING_TABLES,
        int(cap),
        bool(record),
    )
    return flown


def warm() -> None:
    """Compile the kernel (or load it from numba's cache) by flying one tiny recorded tour.

    Every batch uses the same argument types, so this one call covers all later ones; ``make
    test`` runs it first, so the test suite's worker processes load the cache instead of each
    compiling the kernel at once.
    """
    from sitl_sim.core.spec import NodeTruth

    world = World(
        nodes=(NodeTruth(id="n1", position_m=(0.0, 0.0), dipole=(0.0, 0.0, 1.0), req_bits=1.0),)
    )
    plan = _tour.TourPlan(
        waypoints_m=np.zeros((1, 2)),
        served_node=np.zeros(1, dtype=np.intp),
        mode=_tour.ServiceMode.LEARNING,
        p_target_frac=np.ones(1),
        rt_db=np.zeros(1),
        sigma_frac=np.full(1, 0.2),
        phi_per_db=np.ones(1),
    )
    fly_lanes([world], [plan], [np.random.default_rng(0)], record=True, cap=10)


if __name__ == "__main__":
    warm()
