"""Beyond the paper: how far each flight and each learner sits from the optimum.

- `shannon_efficiency`: E_oracle/E_flown of recorded flights, the water-filling oracle of
  ``bounds.py`` run over each node's probe-SNR log. With several nodes each node is given the
  whole log (a relaxation: the aircraft really serves one node at a time), so the value stays a
  lower bound on what any power schedule along that path could cost.
- `best_policy_energy`: the best energy inside the policy class found by an exhaustive
  noise-free search: waypoint(s) at the TRUE node position(s), σ = 0, a grid over (P_target, R_T)
  shared by all nodes, then a finer grid around the best cell; only tours with d ≤ d_max count.
- `analytic_bounds_j`: the per-bit and flight-time bounds of a problem.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ferry_gcs.experiments import bounds
from ferry_gcs.experiments.lanes import tour_order
from ferry_gcs.learning.types import FloatArray
from sitl_sim.core import ServiceMode, TourPlan, Trajectory, World, fly_tours
from sitl_sim.core.problems import Problem

__all__ = [
    "BestPolicy",
    "analytic_bounds_j",
    "best_policy_energy",
    "oracle_energy_j",
    "shannon_efficiency",
]

_P_GRID = np.linspace(0.05, 1.0, 20)
_RT_GRID_DB = np.linspace(-40.0, 20.0, 25)
_REFINE = 9
"""Points per axis of the refinement grid spanning ±1 coarse cell about the best cell."""


def oracle_energy_j(trajectories: Sequence[Trajectory], worlds: Sequence[World]) -> FloatArray:
    """(L,) water-filling oracle energy of each recorded flight, summed over its nodes [J]."""
    n = len(worlds[0].nodes)
    k_max = max(len(t.time_s) for t in trajectories)
    snr_db = np.full((len(trajectories) * n, k_max), np.nan)
    req = np.zeros(len(trajectories) * n)
    for i, (traj, world) in enumerate(zip(trajectories, worlds, strict=True)):
        k = len(traj.time_s)
        snr_db[i * n : (i + 1) * n, :k] = traj.probe_snr_db.T
        req[i * n : (i + 1) * n] = [node.req_bits for node in world.nodes]
    radio, dt_s = worlds[0].radio, worlds[0].aircraft.dt_s
    out = bounds.water_filling_energy_j(
        snr_db, req, dt_s=dt_s, p_max_w=radio.p_max_w, bandwidth_hz=radio.bandwidth_hz
    )
    return out.energy_j.reshape(len(trajectories), n).sum(axis=1)


def shannon_efficiency(
    trajectories: Sequence[Trajectory], worlds: Sequence[World], flown_energy_j: FloatArray
) -> FloatArray:
    """(L,) E_oracle/E_flown of each recorded flight (1 = nothing left to gain on that path)."""
    return oracle_energy_j(trajectories, worlds) / np.asarray(flown_energy_j)


def analytic_bounds_j(world: World, d_max_m: float) -> tuple[float, float]:
    """(per-bit, flight-time) lower bounds of a problem, summed over its nodes [J]."""
    radio, ac = world.radio, world.aircraft
    g_max = bounds.max_channel_gain(ac.altitude_m, radio.path_loss_exp, radio.d0_m)
    kw = {"noise_w": radio.noise_w, "bandwidth_hz": radio.bandwidth_hz, "g_max": g_max}
    t_s = d_max_m / ac.speed_mps
    per_bit = sum(bounds.per_bit_bound_j(n.req_bits, **kw) for n in world.nodes)
    flight = sum(
        bounds.flight_time_bound_j(n.req_bits, flight_time_s=t_s, **kw) for n in world.nodes
    )
    return per_bit, flight


@dataclass(frozen=True, slots=True, kw_only=True)
class BestPolicy:
    """The best noise-free in-class tour of one problem."""

    energy_j: float
    """Its total node energy [J] (NaN if no grid point stayed within d_max)."""
    length_m: float
    p_target_frac: float
    rt_db: float


def _fly_grid(
    problem: Problem, p_frac: FloatArray, rt_db: FloatArray, d_max_m: float
) -> tuple[FloatArray, FloatArray]:
    world, order = problem.world, tour_order(problem)
    n = len(world.nodes)
    truth = np.array([node.position_m for node in world.nodes])[list(order)]
    plans = [TourPlan(waypoints_m=truth, served_node=np.array(order, dtype=np.intp),
                      mode=ServiceMode.LEARNING, p_target_frac=np.full(n, p),
                      rt_db=np.full(n, rt), sigma_frac=np.zeros(n), phi_per_db=np.ones(n),
                      d_max_m=d_max_m)
             for p, rt in zip(p_frac, rt_db, strict=True)]  # fmt: skip
    # σ = 0 draws nothing; the generators only satisfy the per-lane contract.
    rngs = [np.random.default_rng(0) for _ in plans]
    cap = int(4.0 * d_max_m / (world.aircraft.speed_mps * world.aircraft.dt_s)) + 1000
    batch = fly_tours([world] * len(plans), plans, rngs, max_steps=cap)
    energy = np.where(batch.aborted, np.inf, batch.energy_j.sum(axis=1))
    return energy, batch.length_m


def _best(energy: FloatArray, length: FloatArray, d_max_m: float) -> int | None:
    ok = np.isfinite(energy) & (length <= d_max_m)
    if not ok.any():
        return None
    return int(np.argmin(np.where(ok, energy, np.inf)))


def best_policy_energy(problem: Problem, d_max_m: float) -> BestPolicy:
    """Exhaustive noise-free search of (P_target, R_T) with the waypoints at the true nodes."""
    pp, rr = (g.ravel() for g in np.meshgrid(_P_GRID, _RT_GRID_DB, indexing="ij"))
    energy, length = _fly_grid(problem, pp, rr, d_max_m)
    i = _best(energy, length, d_max_m)
    if i is None:
        return BestPolicy(energy_j=np.nan, length_m=np.nan, p_target_frac=np.nan, rt_db=np.nan)
    dp, dr = _P_GRID[1] - _P_GRID[0], _RT_GRID_DB[1] - _RT_GRID_DB[0]
    p_fine = np.clip(np.linspace(pp[i] - dp, pp[i] + dp, _REFINE), 0.01, 1.0)
    r_fine = np.linspace(rr[i] - dr, rr[i] + dr, _REFINE)
    fp, fr = (g.ravel() for g in np.meshgrid(p_fine, r_fine, indexing="ij"))
    e2, l2 = _fly_grid(problem, fp, fr, d_max_m)
    cand_e = np.concatenate([[energy[i]], e2])
    cand_l = np.concatenate([[length[i]], l2])
    cand_p, cand_r = np.concatenate([[pp[i]], fp]), np.concatenate([[rr[i]], fr])
    j = _best(cand_e, cand_l, d_max_m)
    assert j is not None  # the coarse best is among the candidates
    return BestPolicy(
        energy_j=float(cand_e[j]),
        length_m=float(cand_l[j]),
        p_target_frac=float(cand_p[j]),
        rt_db=float(cand_r[j]),
    )
