"""``fly_tours`` compiled with numba: whole tours lane by lane, the same model as the numpy path.

Why: the numpy path (``tour.step_tours`` + ``field.step_field``) pays numpy's per-call overhead
on every step, ~0.28 ms per step at the lab's 125 lanes, and its per-element cost (~2 µs per
lane-step) cannot reach the lab's paper-scale target. Here one compiled call flies every lane to
its end, one after the other, with scalar arithmetic.

The kernel is a line-by-line scalar transcription of ``tour.step_tours`` (steps 1-6 of its
docstring), ``guidance``, ``kinematics``, ``radio``, ``field.step_field`` and the ``sampling``
truncated normal (the same erfcx table, Acklam start and Halley step), in the same order of
floating-point operations where that order is visible. The numpy path stays the reference: the
two agree to ~1e-12 relative (numpy's SIMD transcendentals and libm differ in the last bits), and
exactly in every integer and boolean (tests/unit/sitl_sim/core/test_core_compiled.py).

Randomness: lane i consumes its uniforms exactly as the numpy path does, in blocks of
``UNIFORM_BLOCK`` read through the bit generator's ctypes ``next_double``, which is what
``Generator.random`` itself calls. A block is drawn at the start and at every step k > 0 with
k % UNIFORM_BLOCK == 0, so lane i's generator ends where a one-lane numpy ``fly_tours`` leaves it
(a multi-lane numpy batch refills blocks for lanes that already finished; nothing reads those).
The generators are advanced without taking their locks: do not share one across threads while a
batch flies.

Model constants (guard margins, the exponent clip, the erfcx table, UNIFORM_BLOCK) are passed to
the kernel as arguments, never frozen into it as globals: numba's on-disk cache is keyed on this
file only, so a constant changed in another module must not leave a stale kernel behind.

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
from typing import Any

import numba
import numpy as np

from sitl_sim.core import field as _field
from sitl_sim.core import guidance as _guidance
from sitl_sim.core import sampling as _sampling
from sitl_sim.core import tour as _tour
from sitl_sim.core.spec import World

__all__ = ["fly_lanes", "warm"]


def _njit(fn: Callable[..., Any]) -> Any:
    """``numba.njit(cache=True)`` with the read-only-install fallbacks of the module docstring."""
    try:
        return numba.njit(cache=True, error_model="numpy")(fn)
    except RuntimeError:
        # "cannot cache function ...: no locator available": no writable in-tree or user cache.
        pass
    numba.config.CACHE_DIR = os.path.join(tempfile.gettempdir(), f"ferry-numba-{os.getuid()}")
    try:
        return numba.njit(cache=True, error_model="numpy")(fn)
    except RuntimeError:
        return numba.njit(error_model="numpy")(fn)


# The kernel's ``consts`` argument: the model's constants, read from the numpy modules at import.
(
    _C_GUARD_ENTER,
    _C_GUARD_LEAVE,
    _C_EXP_CLIP,
    _C_BLOCK,
    _C_X_MAX,
    _C_WIDTH,
    _C_PIECES,
    _C_P_LOW,
    _C_SQRT_2PI,
    _C_NEG_INV_SQRT2,
    _C_INV_SQRT_2PI,
) = range(11)
_CONSTS = np.array(
    [
        _guidance.GUARD_ENTER_FRAC,
        _guidance.GUARD_LEAVE_FRAC,
        _field.EXP_CLIP,
        float(_field.UNIFORM_BLOCK),
        _sampling.ERFCX_X_MAX,
        _sampling.ERFCX_WIDTH,
        float(_sampling.ERFCX_PIECES),
        _sampling.PPF_P_LOW,
        math.sqrt(2.0 * math.pi),
        -1.0 / math.sqrt(2.0),
        1.0 / math.sqrt(2.0 * math.pi),
    ]
)
_ERFCX_COEF_T = np.ascontiguousarray(_sampling.ERFCX_COEF_T)
"""(degree+1, pieces) erfcx polynomial table of sampling.py."""
_ACKLAM = (
    np.array(_sampling.ACKLAM_A),
    np.array((*_sampling.ACKLAM_B, 1.0)),
    np.array(_sampling.ACKLAM_C),
    np.array((*_sampling.ACKLAM_D, 1.0)),
)
"""Acklam's numerator/denominator coefficients as sampling.py evaluates them (B, D end in 1)."""


# -- sampling.py, scalar -------------------------------------------------------------------------
@_njit
def _erfc_nonneg(ax: float, consts: np.ndarray, coef_t: np.ndarray) -> float:
    x_max = consts[_C_X_MAX]
    # NaN and the underflow region (erfc < 6e-296) both read 0, as in sampling.py.
    if not ax < x_max:
        return 0.0
    scaled = ax * (1.0 / consts[_C_WIDTH])
    idx = min(int(scaled), int(consts[_C_PIECES]) - 1)
    t = scaled - idx
    t *= 2.0
    t -= 1.0
    acc = coef_t[0, idx] * t
    acc += coef_t[1, idx]
    for j in range(2, coef_t.shape[0]):
        acc *= t
        acc += coef_t[j, idx]
    return acc * math.exp(-(ax * ax))


@_njit
def _norm_cdf(x: float, consts: np.ndarray, coef_t: np.ndarray) -> float:
    a = x * consts[_C_NEG_INV_SQRT2]
    c = _erfc_nonneg(abs(a), consts, coef_t)
    return 0.5 * (2.0 - c if a < 0.0 else c)


@_njit
def _poly(coefs: np.ndarray, x: float) -> float:
    acc = coefs[0] * x
    acc += coefs[1]
    for j in range(2, coefs.shape[0]):
        acc *= x
        acc += coefs[j]
    return acc


@_njit
def _norm_ppf(
    p: float,
    consts: np.ndarray,
    coef_t: np.ndarray,
    acklam: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray],
) -> float:
    if p <= 0.0:
        return -math.inf
    if p >= 1.0:
        return math.inf
    upper = p > 0.5
    lp = min(max(1.0 - p if upper else p, 1e-300), 0.5)
    q = lp - 0.5
    r = q * q
    x = q * _poly(acklam[0], r) / _poly(acklam[1], r)
    if lp < consts[_C_P_LOW]:
        s = math.sqrt(-2.0 * math.log(lp))
        x = _poly(acklam[2], s) / _poly(acklam[3], s)
    # One Halley step on the accurate lower-tail CDF, as sampling._ppf_lower.
    e = _norm_cdf(x, consts, coef_t) - lp
    u = e * consts[_C_SQRT_2PI] * math.exp(0.5 * min(x * x, 1400.0))
    if x > -36.0:
        x = x - u / (1.0 + 0.5 * x * u)
    return -x if upper else x


@_njit
def _truncated_normal(
    mean: float,
    sigma: float,
    uniform: float,
    consts: np.ndarray,
    coef_t: np.ndarray,
    acklam: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray],
) -> tuple[float, float, float, float, float]:
    """The draw u on [0, 1], the standardised bounds α, β and Φ(α), Φ(β) (for the exact score)."""
    a = (0.0 - mean) / sigma
    b = (1.0 - mean) / sigma
    lo = _norm_cdf(a, consts, coef_t)
    hi = _norm_cdf(b, consts, coef_t)
    p = lo + uniform * (hi - lo)
    x = _norm_ppf(p, consts, coef_t, acklam)
    return min(max(mean + sigma * x, 0.0), 1.0), a, b, lo, hi


@_njit
def _wrap(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


# -- the tours ------------------------------------------------------------------------------------
@_njit
def _grown(log: np.ndarray) -> np.ndarray:
    """The trajectory log with twice the rows (a separate function: cheaper to compile)."""
    out = np.empty((2 * log.shape[0], log.shape[1]))
    out[: log.shape[0]] = log
    return out


@_njit
def _fly_kernel(
    next_double: Any,
    rng_states: np.ndarray,
    consts: np.ndarray,
    start_x: np.ndarray,
    start_y: np.ndarray,
    wp_x: np.ndarray,
    wp_y: np.ndarray,
    wp_node: np.ndarray,
    n_legs: np.ndarray,
    end_x: np.ndarray,
    end_y: np.ndarray,
    speed: np.ndarray,
    omega: np.ndarray,
    radius: np.ndarray,
    direction: np.ndarray,
    acceptance: np.ndarray,
    arrival: np.ndarray,
    altitude: np.ndarray,
    d_hardmax: np.ndarray,
    node_x: np.ndarray,
    node_y: np.ndarray,
    node_z: np.ndarray,
    dip_x: np.ndarray,
    dip_y: np.ndarray,
    dip_z: np.ndarray,
    req: np.ndarray,
    ple: np.ndarray,
    d0: np.ndarray,
    p_max: np.ndarray,
    noise: np.ndarray,
    duty: np.ndarray,
    bandwidth: np.ndarray,
    src_xyz: np.ndarray,
    src_p: np.ndarray,
    p_target: np.ndarray,
    rt: np.ndarray,
    sigma: np.ndarray,
    phi: np.ndarray,
    learning: np.ndarray,
    d_max: np.ndarray,
    truncated_score: np.ndarray,
    dt: float,
    cap: int,
    record: bool,
    coef_t: np.ndarray,
    acklam: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray],
    out_length: np.ndarray,
    out_steps: np.ndarray,
    out_remaining: np.ndarray,
    out_energy: np.ndarray,
    out_elig: np.ndarray,
    out_flags: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Fly every lane; fill the out_* arrays; return the trajectory log when ``record``.

    out_flags columns: failsafe, aborted (incl. not reaching c), reached_end. The log is one
    array, lane after lane (lane i is rows offsets[i]:offsets[i+1]), one row per step with the
    values after it: x, y, heading, roll, power, served node (−1 none), then the n probe SNRs
    [dB]. One array rather than three: the log's growth code costs compile time.
    """
    n_lanes, n = req.shape
    n_src = src_p.shape[1]
    block_len = int(consts[_C_BLOCK])
    guard_enter, guard_leave = consts[_C_GUARD_ENTER], consts[_C_GUARD_LEAVE]
    exp_clip = consts[_C_EXP_CLIP]
    inv_sqrt_2pi = consts[_C_INV_SQRT_2PI]
    block = np.empty(block_len)
    snr = np.empty(n)
    has = np.empty(n, dtype=np.bool_)
    offsets = np.zeros(n_lanes + 1, dtype=np.int64)
    rows_cap = 1024 if record else 0
    log_cols = 6 + n
    log = np.empty((rows_cap, log_cols))
    rows = 0
    for i in range(n_lanes):
        state = rng_states[i]
        for b in range(block_len):
            block[b] = next_double(state)
        # Lane constants.
        v, om, r_turn, dirn = speed[i], omega[i], radius[i], direction[i]
        alt, hardmax, dmax = altitude[i], d_hardmax[i], d_max[i]
        eps, d0sq, pmax = ple[i, 0], d0[i, 0] * d0[i, 0], p_max[i, 0]
        bw, duty_i, learn = bandwidth[i, 0], duty[i, 0], learning[i, 0]
        noise_i = noise[i, 0]
        truncated = truncated_score[i]
        legs = n_legs[i]
        # State at a (start_tours).
        x, y = start_x[i], start_y[i]
        leg = 0
        if legs > 0:
            tx, ty, node = wp_x[i, 0], wp_y[i, 0], wp_node[i, 0]
        else:
            tx, ty, node = end_x[i], end_y[i], -1
        h = math.atan2(tx - x, ty - y)
        flown = 0.0
        on_circle = False
        guard = False
        aborted = False
        reached = False
        failsafe = False
        steps = 0
        for j in range(n):
            out_remaining[i, j] = req[i, j]
            out_energy[i, j] = 0.0
            out_elig[i, j, 0] = 0.0
            out_elig[i, j, 1] = 0.0
        for k in range(cap):
            if k > 0 and k % block_len == 0:
                for b in range(block_len):
                    block[b] = next_double(state)
            # 1. Guidance.
            if node < 0:
                bearing = math.atan2(tx - x, ty - y)
                error = _wrap(bearing - h)
                side = 1.0 if error >= 0.0 else -1.0
                ox = x + side * r_turn * math.cos(h)
                oy = y - side * r_turn * math.sin(h)
                gap = math.hypot(tx - ox, ty - oy)
                if guard:
                    guard = gap < r_turn * (1.0 + guard_leave)
                else:
                    guard = gap < r_turn * (1.0 + guard_enter)
                turn = 0.0 if guard else min(max(error / dt, -om), om)
            elif on_circle:
                turn = dirn * om
            else:
                dist = math.hypot(tx - x, ty - y)
                offset = math.asin(min(r_turn / max(dist, 1e-12), 1.0))
                desired = math.atan2(tx - x, ty - y) - dirn * offset
                turn = min(max(_wrap(desired - h) / dt, -om), om)
            # 2. Kinematics.
            h = _wrap(h + turn * dt)
            step_m = v * dt
            x = x + step_m * math.sin(h)
            y = y + step_m * math.cos(h)
            roll = (0.5 * math.pi) * math.tanh(2.0 * turn)
            flown = flown + v * dt
            # 3. Hard limit.
            if flown > hardmax and not aborted:
                aborted = True
                leg = legs
                on_circle = False
                guard = False
                tx, ty, node = end_x[i], end_y[i], -1
            # 4. Arrival.
            looping = node >= 0
            dist = math.hypot(tx - x, ty - y)
            if looping and dist <= arrival[i]:
                on_circle = True
            reached = (not looping) and dist <= acceptance[i]
            # 5. Field at the new pose.
            field_on_circle = on_circle and looping
            uniform = block[k % block_len]
            s = math.sin(roll)
            ax = s * math.cos(h)
            ay = -s * math.sin(h)
            az = math.cos(roll)
            for j in range(n):
                has[j] = out_remaining[i, j] > 0.0
            src_w = 0.0
            for q in range(n_src):
                sx = src_xyz[i, q, 0] - x
                sy = src_xyz[i, q, 1] - y
                sz = src_xyz[i, q, 2] - alt
                sd = sx * sx + sy * sy + sz * sz
                src_w += src_p[i, q] * (max(sd, d0sq) / d0sq) ** (-0.5 * eps)
            talking = 0.0
            for j in range(n):
                dx = node_x[i, j] - x
                dy = node_y[i, j] - y
                dz = node_z[i, j] - alt
                dsq = dx * dx + dy * dy + dz * dz
                dot = ax * dx + ay * dy + az * dz
                g_air = 1.0 - dot * dot / max(dsq, 1e-300)
                dot = dip_x[i, j] * dx + dip_y[i, j] * dy + dip_z[i, j] * dz
                g_node = 1.0 - dot * dot / max(dsq, 1e-300)
                gain = g_air * g_node * (max(dsq, d0sq) / d0sq) ** (-0.5 * eps)
                snr[j] = pmax * gain
                if has[j]:
                    talking += snr[j]
            for j in range(n):
                others = 0.0
                if n > 1:
                    others = talking - (snr[j] if has[j] else 0.0)
                snr[j] = snr[j] / (noise_i + src_w + duty_i * others)
            opportunistic = learn and not field_on_circle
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
            served = has[idx] and (opportunistic or node >= 0)
            if flown > dmax:
                failsafe = True
            power = 0.0
            served_node = -1
            if served:
                snr_s = snr[idx]
                s_db = 10.0 * math.log10(max(snr_s, 1e-30))
                p_t, ph = p_target[i, idx], phi[i, idx]
                z = min(ph * (rt[i, idx] - s_db), exp_clip)
                sig = 1.0 / (1.0 + math.exp(z))
                mean = p_t * sig
                sg = sigma[i, idx]
                if sg > 0.0:
                    u, a, b, lo, hi = _truncated_normal(mean, sg, uniform, consts, coef_t, acklam)
                    scaled = (u - mean) / (sg * sg)
                    if truncated:
                        # sampling.truncated_normal_mean_score: minus (φ(α) − φ(β))/(σ·Z).
                        pdf_a = math.exp(-0.5 * a * a) * inv_sqrt_2pi
                        pdf_b = math.exp(-0.5 * b * b) * inv_sqrt_2pi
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
                bits = bw * math.log2(1.0 + u * snr_s) * dt
                need = out_remaining[i, idx]
                power = u * pmax
                if bits >= need:
                    out_energy[i, idx] += power * dt * (need / bits)
                    out_remaining[i, idx] = 0.0
                else:
                    out_energy[i, idx] += power * dt
                    out_remaining[i, idx] = need - bits
                out_elig[i, idx, 0] += e_p
                out_elig[i, idx, 1] += e_rt
                served_node = idx
            # 6. Release.
            if field_on_circle and out_remaining[i, max(node, 0)] <= 0.0:
                leg += 1
                on_circle = False
                guard = False
                if leg >= legs:
                    tx, ty, node = end_x[i], end_y[i], -1
                else:
                    tx, ty, node = wp_x[i, leg], wp_y[i, leg], wp_node[i, leg]
            steps += 1
            if record:
                if rows == log.shape[0]:
                    log = _grown(log)
                log[rows, 0] = x
                log[rows, 1] = y
                log[rows, 2] = h
                log[rows, 3] = roll
                log[rows, 4] = power
                log[rows, 5] = served_node
                for j in range(n):
                    log[rows, 6 + j] = 10.0 * math.log10(max(snr[j], 1e-30))
                rows += 1
            if reached:
                break
        out_length[i] = flown
        out_steps[i] = steps
        out_flags[i, 0] = failsafe
        out_flags[i, 1] = aborted or not reached
        out_flags[i, 2] = reached
        offsets[i + 1] = rows
    return offsets, log[:rows]


def _c(a: np.ndarray, dtype: Any = np.float64) -> np.ndarray:
    # One array layout and dtype per argument, so numba compiles (and caches) one specialisation.
    return np.ascontiguousarray(a, dtype=dtype)


def fly_lanes(
    worlds: Sequence[World],
    plans: Sequence[_tour.TourPlan],
    rngs: Sequence[np.random.Generator],
    *,
    record: bool,
    cap: int,
) -> dict[str, Any]:
    """Fly L lanes with the kernel; the raw per-lane arrays ``batch.fly_tours`` wraps.

    ``rngs`` must all use one BitGenerator class (``batch.fly_tours`` checks); validation of
    worlds and plans is ``tour.start_tours``' own (the lanes are packed by the same code).
    """
    if not (len(worlds) == len(plans) == len(rngs)) or not worlds:
        raise ValueError("need equally many (>= 1) worlds, plans and rngs")
    ln = _tour.tour_lanes(worlds, plans)
    f = ln.field
    n_lanes, n = f.req_bits.shape
    bit_generators = [r.bit_generator for r in rngs]
    next_double = bit_generators[0].ctypes.next_double
    states = np.array([bg.ctypes.state_address for bg in bit_generators], dtype=np.uint64)
    out_length = np.zeros(n_lanes)
    out_steps = np.zeros(n_lanes, dtype=np.intp)
    out_remaining = np.zeros((n_lanes, n))
    out_energy = np.zeros((n_lanes, n))
    out_elig = np.zeros((n_lanes, n, 2))
    out_flags = np.zeros((n_lanes, 3), dtype=np.bool_)
    start = np.array([w.start_m for w in worlds], dtype=np.float64)
    offsets, log = _fly_kernel(
        next_double,
        states,
        _CONSTS,
        _c(start[:, 0]),
        _c(start[:, 1]),
        _c(ln.wp_x_m),
        _c(ln.wp_y_m),
        _c(ln.wp_node, np.intp),
        _c(ln.n_legs, np.intp),
        _c(ln.end_x_m),
        _c(ln.end_y_m),
        _c(ln.speed_mps),
        _c(ln.omega_rps),
        _c(ln.radius_m),
        _c(ln.direction),
        _c(ln.acceptance_m),
        _c(ln.arrival_m),
        _c(ln.altitude_m),
        _c(ln.d_hardmax_m),
        _c(f.node_x_m),
        _c(f.node_y_m),
        _c(f.node_z_m),
        _c(f.dipole_x),
        _c(f.dipole_y),
        _c(f.dipole_z),
        _c(f.req_bits),
        _c(f.path_loss_exp),
        _c(f.d0_m),
        _c(f.p_max_w),
        _c(f.noise_w),
        _c(f.duty),
        _c(f.bandwidth_hz),
        _c(f.source_xyz_m),
        _c(f.source_p_w),
        _c(f.p_target_frac),
        _c(f.rt_db),
        _c(f.sigma_frac),
        _c(f.phi_per_db),
        _c(f.learning, np.bool_),
        _c(f.d_max_m),
        _c(f.truncated_score, np.bool_),
        float(f.dt_s),
        int(cap),
        bool(record),
        _ERFCX_COEF_T,
        _ACKLAM,
        out_length,
        out_steps,
        out_remaining,
        out_energy,
        out_elig,
        out_flags,
    )
    return {
        "length_m": out_length,
        "steps": out_steps,
        "remaining_bits": out_remaining,
        "req_bits": f.req_bits,
        "energy_j": out_energy,
        "eligibility": out_elig,
        "failsafe": out_flags[:, 0].copy(),
        "aborted": out_flags[:, 1].copy(),
        "reached_end": out_flags[:, 2].copy(),
        "dt_s": float(f.dt_s),
        "log": (offsets, log) if record else None,
    }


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
