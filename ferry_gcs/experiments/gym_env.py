"""A Gymnasium environment of the paper's data-ferry problem: one step = one tour.

``gymnasium.make("ferry_gcs:ferry/DataFerry-v0", preset="single-node" | "five-node")`` works
from a bare interpreter: Gymnasium imports ``ferry_gcs`` first, and ``import ferry_gcs``
registers ``ferry/DataFerry-v0`` whenever gymnasium is already imported (so ``import gymnasium;
import ferry_gcs`` registers it too). ``import ferry_gcs.experiments.gym_env`` always registers
it. (Gymnasium ≥ 1.0 no longer loads entry-point plugins, so a pyproject entry point would not;
``ferry_gcs`` does not import gymnasium itself: it costs ≈ 1 s at every CLI start.)

- ``reset(seed=…)`` draws a new problem of the preset (``sitl_sim.core.problems``) from the env's
  generator and flies its Reference tour once: d_max = ``reference_factor`` × its length, and its
  per-node energies scale the observation.
- The action (flat ``Box``, float32) is the parameter vector of ``cmaes.SearchBox``:
  ``[waypoint offsets from the assumed node positions, (m, 2) in tour order [m], within
  ±waypoint_box_m; P_target per node in [0, 1]; R_T per node in [−40, 40] dB]``. Actions
  outside the box are clipped into it. Agents that want [−1, 1] wrap the env in
  ``gymnasium.wrappers.RescaleAction``.
- The tour flies the learning autopilot with the paper's exploration noise on top of the action:
  waypoints u = action + N(0, σ_w²) (eq. 8), node power drawn with σ (eq. 13). ``waypoint_sigma_m``
  and ``power_sigma_frac`` set them (0 and 0 make the env deterministic given the problem).
- Observation (flat ``Box``, float32): ``[d/d_max, E_j / E_ref,j per node (mission order), the
  action just flown (clipped)]``. After ``reset`` it describes the Reference tour (d/d_max = 1 /
  reference_factor, energies 1, R_T at its lower bound, P_target 1).
- Reward: ``reward="eq7"`` (default) is eq. (7), ``ferry_gcs.learning.reward`` (ρ = 3 by
  default): −(Σ E_j [J] + max(0, d − d_max)[m]^ρ), so a random action that overruns badly scores
  ≈ −1e7 at paper scale. ``reward="relative"`` is the same two terms made scale-free:
  −(Σ E_j / E_ref + (max(0, d − d_max) / d_max)^ρ), E_ref = the Reference tour's total energy:
  the Reference tour scores −1 (when d ≤ d_max), random actions ≈ −1 to −100 instead of ≈ −1e7.
  It weighs the overrun in units of d_max rather than metres, so it is a different trade-off
  from the paper's, not a rescaling of it.
- An episode is ``n_tours`` tours on one problem, then ``truncated``; it never terminates.
  ``info`` carries ``energy_j``, ``length_m``, ``d_max_m``, ``reference_energy_j``,
  ``energy_ratio`` and ``failsafe``.

Every draw (problem, waypoint noise, power noise) comes from ``self.np_random``, so a seed
reproduces an episode exactly.
"""

from __future__ import annotations

from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces

from ferry_gcs import GYM_ENV_ID, register_gym_env
from ferry_gcs.experiments import lanes
from ferry_gcs.experiments.cmaes import SearchBox, proposal_from_params
from ferry_gcs.experiments.runner import warn_if_no_kernel
from ferry_gcs.learning import LearnerConfig, ProblemInfo, tour_reward
from ferry_gcs.learning.types import FloatArray
from sitl_sim.core import fly_tours
from sitl_sim.core.problems import PRESETS, Problem, generate_problem

__all__ = ["ENV_ID", "REWARDS", "DataFerryEnv"]

ENV_ID = GYM_ENV_ID
REWARDS = ("eq7", "relative")
_N_NODES = {"single-node": 1, "five-node": 5}


class DataFerryEnv(gymnasium.Env[np.ndarray, np.ndarray]):
    """One tour per step on a random problem of a preset (see module docstring)."""

    metadata: dict[str, Any] = {"render_modes": []}  # noqa: RUF012 (gymnasium's convention)

    def __init__(
        self,
        preset: str = "single-node",
        *,
        n_tours: int = 100,
        waypoint_box_m: float = 10.0,
        waypoint_sigma_m: float = 1.0,
        power_sigma_frac: float = 0.2,
        reference_factor: float = 2.0,
        rho: float = 3.0,
        reward: str = "eq7",
    ) -> None:
        if preset not in PRESETS:
            raise ValueError(f"unknown preset {preset!r}; expected one of {', '.join(PRESETS)}")
        if n_tours < 1:
            raise ValueError(f"n_tours must be ≥ 1, got {n_tours}")
        if waypoint_sigma_m < 0.0 or power_sigma_frac < 0.0:
            raise ValueError("exploration noise must be ≥ 0")
        if reference_factor <= 0.0:
            raise ValueError(f"reference_factor must be > 0, got {reference_factor}")
        if reward not in REWARDS:
            raise ValueError(f"unknown reward {reward!r}; expected one of {', '.join(REWARDS)}")
        self.reward = reward
        warn_if_no_kernel()
        self.preset, self.n_tours = preset, n_tours
        self.reference_factor = reference_factor
        self.config = LearnerConfig(
            waypoint_sigma_m=waypoint_sigma_m, power_sigma_frac=power_sigma_frac, rho=rho
        )
        n = _N_NODES[preset]
        self.box = SearchBox(n_waypoints=n, n_nodes=n, waypoint_box_m=waypoint_box_m,
                             p_target_bounds=self.config.p_target_bounds,
                             rt_bounds_db=self.config.rt_bounds_db)  # fmt: skip
        self.action_space = spaces.Box(
            self.box.lower.astype(np.float32), self.box.upper.astype(np.float32), dtype=np.float32
        )
        low = np.concatenate([np.zeros(1 + n), self.box.lower]).astype(np.float32)
        high = np.concatenate([np.full(1 + n, np.inf), self.box.upper]).astype(np.float32)
        self.observation_space = spaces.Box(low, high, dtype=np.float32)
        self.problem: Problem | None = None
        self.info: ProblemInfo | None = None
        self._ref_node_j = np.ones(n)
        self._tours = 0

    @property
    def reference_action(self) -> np.ndarray:
        """The action closest to Reference: no offset, P_target = 1, R_T at its lower bound."""
        n = self.box.n_nodes
        x = self.box.join(np.zeros((n, 2)), np.ones(n), np.full(n, self.box.rt_bounds_db[0]))
        return self.box.clip(x).astype(np.float32)

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Draw a new problem and fly its Reference tour; observe that tour."""
        super().reset(seed=seed)
        rng = self.np_random
        self.problem = generate_problem(self.preset, rng=rng)
        ref = fly_tours([self.problem.world], [lanes.reference_plan(self.problem)], [rng]).lane(0)
        d_max_m = self.reference_factor * ref.length_m
        self._ref_node_j = np.maximum(ref.energy_j, np.finfo(np.float64).tiny)
        self.info = lanes.problem_info(
            self.problem, d_max_m=d_max_m, reference_energy_j=float(ref.energy_j.sum())
        )
        self._tours = 0
        obs = self._observation(ref.length_m, ref.energy_j, self.reference_action)
        return obs, self._info_dict(ref.length_m, ref.energy_j, ref.failsafe)

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """Fly one tour with the action's waypoints and power parameters (eq. 7 reward)."""
        if self.problem is None or self.info is None:
            raise RuntimeError("call reset() before step()")
        x = self.box.clip(np.asarray(action, dtype=np.float64).reshape(-1))
        proposal = proposal_from_params(x, self.box, self.info, self.config, rng=self.np_random)
        plan = lanes.plan_from_proposal(proposal, self.info.tour_order, d_max_m=self.info.d_max_m)
        batch = fly_tours([self.problem.world], [plan], [self.np_random])
        report = lanes.reports(batch, [self.problem.req_bits], [self._tours])[0]
        if self.reward == "eq7":
            r = tour_reward(report, self.info.d_max_m, rho=self.config.rho)
        else:
            over = max(0.0, report.length_m - self.info.d_max_m) / self.info.d_max_m
            energy = sum(n.energy_j for n in report.nodes) / self.info.reference_energy_j
            r = -(energy + over**self.config.rho)
        self._tours += 1
        length_m, energy_j = float(batch.length_m[0]), batch.energy_j[0]
        obs = self._observation(length_m, energy_j, x)
        truncated = self._tours >= self.n_tours
        info = self._info_dict(length_m, energy_j, bool(batch.failsafe[0]))
        return obs, float(r), False, truncated, info

    def _observation(self, length_m: float, energy_j: FloatArray, x: FloatArray) -> np.ndarray:
        assert self.info is not None
        ratio = np.asarray(energy_j, dtype=np.float64) / self._ref_node_j
        obs = np.concatenate([[length_m / self.info.d_max_m], ratio, self.box.clip(x)])
        return obs.astype(np.float32)

    def _info_dict(self, length_m: float, energy_j: FloatArray, failsafe: bool) -> dict[str, Any]:
        assert self.info is not None
        total_j = float(np.sum(energy_j))
        return {"energy_j": total_j, "length_m": float(length_m), "d_max_m": self.info.d_max_m,
                "reference_energy_j": self.info.reference_energy_j,
                "energy_ratio": total_j / self.info.reference_energy_j,
                "failsafe": bool(failsafe)}  # fmt: skip


register_gym_env()
