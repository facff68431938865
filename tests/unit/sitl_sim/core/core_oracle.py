"""A plain per-step scalar tour (math-module floats), the correctness oracle for fly_tours.

Written straight from docs/MODEL.md and the ``tour.py`` / ``field.py`` docstrings, sharing no code
with the batched simulator: its own geometry, radio, guidance, and a truncated normal from
``math.erfc`` and ``statistics.NormalDist.inv_cdf``. It draws its uniforms exactly as the field
does (blocks of UNIFORM_BLOCK from the lane's rng, one per step).
"""

from __future__ import annotations

import math
import statistics
from dataclasses import dataclass, field

import numpy as np

from sitl_sim.core import UNIFORM_BLOCK, ServiceMode, TourPlan, World

_ND = statistics.NormalDist()


@dataclass
class ScalarOutcome:
    length_m: float = 0.0
    steps: int = 0
    energy_j: list[float] = field(default_factory=list)
    delivered_bits: list[float] = field(default_factory=list)
    eligibility: list[list[float]] = field(default_factory=list)
    failsafe: bool = False
    aborted: bool = False
    reached_end: bool = False
    power_w: list[float] = field(default_factory=list)


def _wrap(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def _cdf(x: float) -> float:
    return 0.5 * math.erfc(-x / math.sqrt(2.0))


def _pdf(x: float) -> float:
    return math.exp(-0.5 * x * x) / math.sqrt(2.0 * math.pi)


def _truncnorm(mean: float, sigma: float, u: float) -> float:
    lo, hi = _cdf((0.0 - mean) / sigma), _cdf((1.0 - mean) / sigma)
    p = lo + u * (hi - lo)
    x = _ND.inv_cdf(min(max(p, 1e-300), 1.0 - 1e-16))
    return min(max(mean + sigma * x, 0.0), 1.0)


def _sin2(axis: tuple[float, float, float], d: tuple[float, float, float], dsq: float) -> float:
    dot = axis[0] * d[0] + axis[1] * d[1] + axis[2] * d[2]
    return 1.0 - dot * dot / dsq


def _probes(
    world: World,
    pos: tuple[float, float, float],
    dorsal: tuple[float, float, float],
    has: list[bool],
) -> list[float]:
    r = world.radio
    signal = []
    for nd in world.nodes:
        n = math.sqrt(sum(c * c for c in nd.dipole))
        axis = (nd.dipole[0] / n, nd.dipole[1] / n, nd.dipole[2] / n)
        d = (nd.position_m[0] - pos[0], nd.position_m[1] - pos[1], 0.0 - pos[2])
        dsq = d[0] ** 2 + d[1] ** 2 + d[2] ** 2
        loss = (max(math.sqrt(dsq), r.d0_m) / r.d0_m) ** (-r.path_loss_exp)
        signal.append(r.p_max_w * _sin2(dorsal, d, dsq) * _sin2(axis, d, dsq) * loss)
    noise = r.noise_w
    for s in world.noise_sources:
        dist = math.dist(s.position_m, pos)
        noise += s.power_w * (max(dist, r.d0_m) / r.d0_m) ** (-r.path_loss_exp)
    out = []
    for i, s_i in enumerate(signal):
        inter = sum(s for j, s in enumerate(signal) if j != i and has[j])
        out.append(s_i / (noise + r.interference_duty * inter))
    return out


def _guidance(st: dict, tx: float, ty: float, final: bool, w: World) -> float:
    ac = w.aircraft
    r, om, dt = ac.turn_radius_m, ac.max_turn_rate_rps, ac.dt_s
    direction = 1.0 if ac.loiter_clockwise else -1.0
    x, y, h = st["x"], st["y"], st["h"]
    bearing = math.atan2(tx - x, ty - y)
    if final:
        err = _wrap(bearing - h)
        side = 1.0 if err >= 0.0 else -1.0
        ox, oy = x + side * r * math.cos(h), y - side * r * math.sin(h)
        gap = math.hypot(tx - ox, ty - oy)
        r_paper = 1.0 / math.radians(20.0)
        if st["guard"]:
            st["guard"] = gap < r * (1.0 + 1.5 / r_paper)
        else:
            st["guard"] = gap < r * (1.0 + 0.25 / r_paper)
        return 0.0 if st["guard"] else min(max(err / dt, -om), om)
    if st["on_circle"]:
        return direction * om
    dist = math.hypot(tx - x, ty - y)
    desired = bearing - direction * math.asin(min(r / max(dist, 1e-12), 1.0))
    return min(max(_wrap(desired - h) / dt, -om), om)


def fly_scalar(
    w: World, plan: TourPlan, rng: np.random.Generator, max_steps: int = 200_000
) -> ScalarOutcome:
    """One tour, one step at a time, in the order of tour.py's docstring."""
    ac, rad = w.aircraft, w.radio
    n, m = len(w.nodes), len(plan.served_node)
    wps = [(float(p[0]), float(p[1])) for p in np.asarray(plan.waypoints_m).reshape(-1, 2)]
    nodes = [int(k) for k in plan.served_node]
    learning = plan.mode == ServiceMode.LEARNING
    remaining = [nd.req_bits for nd in w.nodes]
    out = ScalarOutcome(energy_j=[0.0] * n, eligibility=[[0.0, 0.0] for _ in range(n)])
    leg = 0

    def target(leg: int) -> tuple[float, float, int]:
        return (*w.end_m, -1) if leg >= m else (*wps[leg], nodes[leg])

    tx, ty, assigned = target(0)
    st = {"x": w.start_m[0], "y": w.start_m[1], "guard": False, "on_circle": False}
    st["h"] = math.atan2(tx - st["x"], ty - st["y"])
    block = rng.random(UNIFORM_BLOCK)
    for k in range(max_steps):
        if k and k % UNIFORM_BLOCK == 0:
            block = rng.random(UNIFORM_BLOCK)
        turn = _guidance(st, tx, ty, assigned < 0, w)
        if assigned >= 0:
            st["guard"] = False
        h = _wrap(st["h"] + turn * ac.dt_s)
        st["h"], st["x"] = h, st["x"] + ac.speed_mps * ac.dt_s * math.sin(h)
        st["y"] = st["y"] + ac.speed_mps * ac.dt_s * math.cos(h)
        roll = 0.5 * math.pi * math.tanh(2.0 * turn)
        out.length_m += ac.speed_mps * ac.dt_s
        out.steps += 1
        if not out.aborted and out.length_m > plan.d_hardmax_m:
            out.aborted, leg, st["on_circle"], st["guard"] = True, m, False, False
            tx, ty, assigned = target(leg)
        final = assigned < 0
        if not final and math.hypot(tx - st["x"], ty - st["y"]) <= (
            ac.turn_radius_m + 0.5 * ac.speed_mps * ac.dt_s
        ):
            st["on_circle"] = True
        reached = final and math.hypot(tx - st["x"], ty - st["y"]) <= ac.acceptance_radius_m
        # Field.
        dorsal = (math.sin(roll) * math.cos(h), -math.sin(roll) * math.sin(h), math.cos(roll))
        has = [rem > 0.0 for rem in remaining]
        snr = _probes(w, (st["x"], st["y"], ac.altitude_m), dorsal, has)
        sel = -1
        if learning and not (st["on_circle"] and not final):
            best = -1.0
            for j in range(n):
                if has[j] and snr[j] > best:
                    sel, best = j, snr[j]
        elif assigned >= 0 and has[assigned]:
            sel = assigned
        out.failsafe = out.failsafe or out.length_m > plan.d_max_m
        power = 0.0
        if sel >= 0:
            s_db = 10.0 * math.log10(max(snr[sel], 1e-30))
            p_t, phi = float(plan.p_target_frac[sel]), float(plan.phi_per_db[sel])
            rt, sigma = max(float(plan.rt_db[sel]), -1e300), float(plan.sigma_frac[sel])
            sig = 1.0 / (1.0 + math.exp(min(phi * (rt - s_db), 700.0)))
            mean = p_t * sig
            sd = sigma * sig if rad.sigmoid_noise else sigma
            u = (
                _truncnorm(mean, sd, float(block[k % UNIFORM_BLOCK]))
                if sigma > 0
                else (min(max(mean, 0.0), 1.0))
            )
            if out.failsafe:
                u = 1.0
            elif sigma > 0.0 and rad.sigmoid_noise:
                # u ~ N(m, s) on [0, 1], m = P_target·g, s = σ·g: the scores of m and s, chained.
                t = (u - mean) / sd
                d_m, d_s = t / sd, (t * t - 1.0) / sd
                if rad.truncated_eligibility:
                    lo, hi = max(-mean / sd, -40.0), min((1.0 - mean) / sd, 40.0)
                    mass = _cdf(hi) - _cdf(lo)
                    d_m -= (_pdf(lo) - _pdf(hi)) / (sd * mass)
                    d_s -= (lo * _pdf(lo) - hi * _pdf(hi)) / (sd * mass)
                dg = -phi * sig * (1.0 - sig)
                out.eligibility[sel][0] += d_m * sig
                out.eligibility[sel][1] += (p_t * d_m + sigma * d_s) * dg
            elif sigma > 0.0:
                z = (u - mean) / sigma**2
                if rad.truncated_eligibility:
                    lo, hi = -mean / sigma, (1.0 - mean) / sigma
                    mass = _cdf(hi) - _cdf(lo)
                    z -= (_pdf(lo) - _pdf(hi)) / (sigma * mass)
                out.eligibility[sel][0] += z * sig
                out.eligibility[sel][1] += -p_t * phi * sig * (1.0 - sig) * z
            bits = rad.bandwidth_hz * math.log2(1.0 + u * snr[sel]) * ac.dt_s
            power = u * rad.p_max_w
            if bits >= remaining[sel]:
                out.energy_j[sel] += power * ac.dt_s * (remaining[sel] / bits)
                remaining[sel] = 0.0
            else:
                out.energy_j[sel] += power * ac.dt_s
                remaining[sel] -= bits
        out.power_w.append(power)
        if st["on_circle"] and not final and remaining[assigned] <= 0.0:
            leg, st["on_circle"], st["guard"] = leg + 1, False, False
            tx, ty, assigned = target(leg)
        if reached:
            out.reached_end = True
            break
    out.delivered_bits = [nd.req_bits - rem for nd, rem in zip(w.nodes, remaining, strict=True)]
    out.aborted = out.aborted or not out.reached_end
    return out
