"""CMA-ES baseline: the black-box optimiser a practitioner would try before the paper's learner.

Search vector per problem, in the layout of ``SearchBox`` (shared with the Gymnasium env):
``x = [waypoint offsets (m, 2) in tour order [m], P_target per node [-], R_T per node [dB]]``,
waypoints = assumed node positions + offsets. Each trial flies ONE candidate (one function
evaluation = one tour) with the same exploration noise as the learners (waypoints drawn about the
candidate with σ_w, eq. 8; node power drawn with σ, eq. 13), and the fitness is −r of eq. (7).
CMA-ES (Hansen's ``cma``) works in a normalised space z ∈ [0, 1]^k, one unit per box side, with
``cma``'s BoundTransform keeping every candidate in the box. It starts where the learners start
(offsets 0, θ_p = [p_target_init, rt_init]). The search restarts with every run (problem), as the
learners' base policies do; nothing carries over between runs, so ``quality`` and ``theta_meta``
stay 0.

``CmaesAgent`` has the ``Agent`` protocol (start_run / propose / observe / end_run) so the lab can
fly it in its lanes; ``make_lab_agent`` is the factory that adds ``cma-es`` to ``make_agent``.
Randomness: ``cma`` is handed a ``randn`` drawing from our own generator and ``seed = nan`` (so it
never touches numpy's global state).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import cma
import numpy as np

from ferry_gcs.experiments.protocols import ALGORITHM_ORDER
from ferry_gcs.learning import (
    Agent,
    LearnerConfig,
    PowerParams,
    ProblemInfo,
    Proposal,
    RunUpdate,
    TourReport,
    TrialUpdate,
    make_agent,
    tour_reward,
)
from ferry_gcs.learning.records import observed_problem, rows, xy_pairs
from ferry_gcs.learning.types import FloatArray

__all__ = [
    "ALGORITHM",
    "LAB_ALGORITHM_ORDER",
    "CmaesAgent",
    "CmaesConfig",
    "SearchBox",
    "initial_params",
    "make_lab_agent",
    "proposal_from_params",
    "search_box",
]

ALGORITHM = "cma-es"
LAB_ALGORITHM_ORDER: tuple[str, ...] = (*ALGORITHM_ORDER, ALGORITHM)
"""The lab's seeding order with ``cma-es`` appended LAST, so no other algorithm's streams move."""


@dataclass(frozen=True, slots=True, kw_only=True)
class CmaesConfig:
    """Settings of the CMA-ES baseline (the learner's noise and bounds come from LearnerConfig)."""

    popsize: int = 6
    """λ: candidates per generation (= tours per CMA update)."""
    sigma0: float = 0.15
    """Initial step size in normalised units (a fraction of each box side): 3 m of a ±10 m
    waypoint box, 0.15 of P_target, 12 dB of R_T."""
    waypoint_box_m: float = 10.0
    """Waypoints may move at most this far from the assumed position, per axis [m]."""

    def __post_init__(self) -> None:
        if self.popsize < 2:
            raise ValueError(f"popsize must be ≥ 2, got {self.popsize}")
        if not (0.0 < self.sigma0 <= 0.5):
            raise ValueError(f"sigma0 must be in (0, 0.5], got {self.sigma0}")
        if not (math.isfinite(self.waypoint_box_m) and self.waypoint_box_m > 0.0):
            raise ValueError(f"waypoint_box_m must be > 0, got {self.waypoint_box_m}")


@dataclass(frozen=True, slots=True, kw_only=True)
class SearchBox:
    """Layout and bounds of the flat parameter vector of one problem (see module docstring)."""

    n_waypoints: int
    n_nodes: int
    waypoint_box_m: float
    p_target_bounds: tuple[float, float] = (0.0, 1.0)
    rt_bounds_db: tuple[float, float] = (-40.0, 40.0)

    @property
    def size(self) -> int:
        """Length of the vector: 2 per waypoint + 2 per node."""
        return 2 * self.n_waypoints + 2 * self.n_nodes

    @property
    def lower(self) -> FloatArray:
        """Lower bounds [m | - | dB], shape (size,)."""
        return self.join(np.full((self.n_waypoints, 2), -self.waypoint_box_m),
                         np.full(self.n_nodes, self.p_target_bounds[0]),
                         np.full(self.n_nodes, self.rt_bounds_db[0]))  # fmt: skip

    @property
    def upper(self) -> FloatArray:
        """Upper bounds [m | - | dB], shape (size,)."""
        return self.join(np.full((self.n_waypoints, 2), self.waypoint_box_m),
                         np.full(self.n_nodes, self.p_target_bounds[1]),
                         np.full(self.n_nodes, self.rt_bounds_db[1]))  # fmt: skip

    def join(self, offsets_m: FloatArray, p_target: FloatArray, rt_db: FloatArray) -> FloatArray:
        """Flat vector from offsets (m, 2) [m], P_target (n,) [-] and R_T (n,) [dB]."""
        return np.concatenate([np.asarray(offsets_m, dtype=np.float64).ravel(),
                               np.asarray(p_target, dtype=np.float64).ravel(),
                               np.asarray(rt_db, dtype=np.float64).ravel()])  # fmt: skip

    def split(self, x: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Inverse of `join`: (offsets (m, 2) [m], P_target (n,) [-], R_T (n,) [dB])."""
        x = np.asarray(x, dtype=np.float64)
        if x.shape != (self.size,):
            raise ValueError(f"parameter vector has shape {x.shape}, expected ({self.size},)")
        k = 2 * self.n_waypoints
        return x[:k].reshape(-1, 2), x[k : k + self.n_nodes], x[k + self.n_nodes :]

    def clip(self, x: FloatArray) -> FloatArray:
        """The vector projected into the box."""
        return np.clip(np.asarray(x, dtype=np.float64), self.lower, self.upper)

    def normalise(self, x: FloatArray) -> FloatArray:
        """x → z ∈ [0, 1]^size (one unit per box side)."""
        return (np.asarray(x, dtype=np.float64) - self.lower) / (self.upper - self.lower)

    def denormalise(self, z: FloatArray) -> FloatArray:
        """z ∈ [0, 1]^size → x."""
        return self.lower + np.asarray(z, dtype=np.float64) * (self.upper - self.lower)


def search_box(info: ProblemInfo, config: LearnerConfig, *, waypoint_box_m: float) -> SearchBox:
    """The search box of a problem: one waypoint per tour stop, power bounds of the learner."""
    return SearchBox(n_waypoints=len(info.tour_order), n_nodes=len(info.node_ids),
                     waypoint_box_m=waypoint_box_m, p_target_bounds=config.p_target_bounds,
                     rt_bounds_db=config.rt_bounds_db)  # fmt: skip


def initial_params(box: SearchBox, config: LearnerConfig) -> FloatArray:
    """Where the learners start: no offset, θ_p = [p_target_init, rt_init] for every node."""
    return box.clip(box.join(np.zeros((box.n_waypoints, 2)),
                             np.full(box.n_nodes, config.p_target_init_frac),
                             np.full(box.n_nodes, config.rt_init_db)))  # fmt: skip


def proposal_from_params(
    x: FloatArray,
    box: SearchBox,
    info: ProblemInfo,
    config: LearnerConfig,
    *,
    rng: np.random.Generator,
) -> Proposal:
    """The tour flown for parameters ``x`` (clipped into the box), with the learners' noise.

    Waypoints u = assumed + offsets + N(0, σ_w² I) (eq. 8, σ_w = ``config.waypoint_sigma_m``;
    no draw when σ_w = 0); each node draws its power with σ = ``config.power_sigma_frac``
    (eq. 13, in the simulator). Learning autopilot (opportunistic service).
    """
    offsets_m, p_target, rt_db = box.split(box.clip(x))
    theta_w = np.asarray(info.initial_waypoints_m, dtype=np.float64) + offsets_m
    sigma_w = config.waypoint_sigma_m
    u_m = theta_w + sigma_w * rng.standard_normal(theta_w.shape) if sigma_w > 0 else theta_w
    power = tuple(PowerParams(p_target_frac=float(p), rt_db=float(rt),
                              sigma_frac=config.power_sigma_frac,
                              phi_per_db=config.power_phi_per_db)
                  for p, rt in zip(p_target, rt_db, strict=True))  # fmt: skip
    return Proposal(waypoints_m=xy_pairs(rows(u_m)), power=power, learning_autopilot=True)


class CmaesAgent:
    """CMA-ES over one problem per run, flown one candidate per trial (see module docstring)."""

    algorithm = ALGORITHM

    def __init__(
        self,
        config: LearnerConfig,
        *,
        seed: int | np.random.SeedSequence,
        cma_config: CmaesConfig | None = None,
    ) -> None:
        self.config = config
        self.cma_config = cma_config if cma_config is not None else CmaesConfig()
        seq = seed if isinstance(seed, np.random.SeedSequence) else np.random.SeedSequence(seed)
        self._explore, self._search = (
            np.random.Generator(np.random.PCG64(s)) for s in seq.spawn(2)
        )
        self._runs = 0
        self._run: dict[str, Any] | None = None

    # -- what the lab reads after each run (no metapolicy here) ---------------------------------
    @property
    def quality(self) -> float:
        """Always 0: CMA-ES has no metapolicy."""
        return 0.0

    @property
    def theta_meta(self) -> FloatArray:
        """Always zeros (2, 2): CMA-ES has no metapolicy."""
        return np.zeros((2, 2))

    @property
    def mean_params(self) -> FloatArray:
        """The search distribution's mean in the SearchBox layout [m | - | dB]."""
        run = self._active()
        # xfavorite is the mean mapped through cma's bound transform (the genotype mean may lie
        # outside [0, 1]).
        return run["box"].denormalise(np.clip(run["es"].result.xfavorite, 0.0, 1.0))

    # -- the Agent protocol ---------------------------------------------------------------------
    def start_run(self, problem: ProblemInfo) -> None:
        """New problem: a fresh CMA-ES started at the learners' initial parameters."""
        if self._run is not None:
            self.end_run()
        box = search_box(problem, self.config, waypoint_box_m=self.cma_config.waypoint_box_m)
        z0 = box.normalise(initial_params(box, self.config))
        search = self._search
        opts = {"bounds": [0.0, 1.0], "popsize": self.cma_config.popsize, "seed": math.nan,
                "randn": lambda lam, n: search.standard_normal((lam, n)),
                "verbose": -9, "verb_log": 0, "verb_disp": 0}  # fmt: skip
        es = cma.CMAEvolutionStrategy(z0, self.cma_config.sigma0, opts)
        self._runs += 1
        self._run = {"problem": problem, "box": box, "es": es, "trial": 0,
                     "asked": [], "told": [], "pending": None}  # fmt: skip

    def propose(self) -> Proposal:
        """The next candidate's tour; the same one again until a non-aborted report arrives."""
        run = self._active()
        if run["pending"] is None:
            if not run["asked"]:
                run["asked"] = list(run["es"].ask())
                run["told"] = []
            z = run["asked"][len(run["told"])]
            x = run["box"].denormalise(z)
            run["pending"] = proposal_from_params(
                x, run["box"], run["problem"], self.config, rng=self._explore
            )
        return run["pending"]

    def greedy_proposal(self) -> Proposal:
        """The search mean flown without exploration noise (`Agent.greedy_proposal`)."""
        run = self._active()
        theta_w, theta_p = self._theta_rows(run)
        power = tuple(PowerParams(p_target_frac=p, rt_db=rt, sigma_frac=0.0,
                                  phi_per_db=self.config.power_phi_per_db)
                      for p, rt in theta_p)  # fmt: skip
        return Proposal(waypoints_m=theta_w, power=power, learning_autopilot=True)

    def observe(self, report: TourReport) -> TrialUpdate:
        """Score the pending candidate (−r of eq. 7, the problem's φ_j); a full generation
        updates CMA-ES."""
        run = self._active()
        before = self._theta_rows(run)
        r, told = self._learn(report)
        after = self._theta_rows(run)
        return TrialUpdate(
            run=self._runs, trial=run["trial"] + (1 if report.aborted else 0),
            tour_id=report.tour_id, aborted=report.aborted, reward=r, metareward=None,
            epoch_step=told, theta_waypoints_before_m=before[0], theta_waypoints_after_m=after[0],
            theta_power_before=before[1], theta_power_after=after[1], pgrl_power_step=None,
            meta_step=None, scores=(), quality=0.0, steering=False)  # fmt: skip

    def learn(self, report: TourReport) -> None:
        """`observe` without its `TrialUpdate` record (as `Agent.learn`)."""
        self._learn(report)

    def _learn(self, report: TourReport) -> tuple[float | None, bool]:
        """Score the pending candidate: (the reward, or None when aborted; CMA-ES was told)."""
        run = self._active()
        problem = observed_problem(run["problem"], run["pending"] is not None, len(report.nodes))
        if report.aborted:
            return None, False
        r = tour_reward(report, problem.d_max_m, rho=self.config.rho, phi=problem.node_weights)
        run["told"].append(-r)
        run["trial"] += 1
        run["pending"] = None
        if len(run["told"]) < len(run["asked"]):
            return r, False
        run["es"].tell(run["asked"], run["told"])
        run["asked"], run["told"] = [], []
        return r, True

    def end_run(self) -> RunUpdate:
        """Close the run (an unfinished generation is dropped); nothing carries over."""
        run = self._active()
        self._run = None
        zeros = rows(np.zeros((2, 2)))
        return RunUpdate(run=self._runs, trials=run["trial"], mu_steps=0,
                         theta_meta_before=zeros, theta_meta_after=zeros, run_quality=0.0,
                         n_scores=0, quality=0.0)  # fmt: skip

    # -- internals ------------------------------------------------------------------------------
    def _active(self) -> dict[str, Any]:
        if self._run is None:
            raise ValueError("no run in progress: call start_run(problem) first")
        return self._run

    def _theta_rows(self, run: dict[str, Any]) -> tuple[Any, Any]:
        """The mean as (θ_w rows in tour order [m], θ_p rows [P_target, R_T]) for TrialUpdate."""
        offsets_m, p_target, rt_db = run["box"].split(self.mean_params)
        theta_w = np.asarray(run["problem"].initial_waypoints_m) + offsets_m
        return rows(theta_w), rows(np.stack([p_target, rt_db], axis=1))


def make_lab_agent(
    algorithm: str,
    config: LearnerConfig,
    *,
    seed: int | np.random.SeedSequence,
    cma_config: CmaesConfig | None = None,
) -> Agent | CmaesAgent:
    """``make_agent`` plus ``cma-es``: the factory the lab runner can call for every lane."""
    if algorithm == ALGORITHM:
        return CmaesAgent(config, seed=seed, cma_config=cma_config)
    return make_agent(algorithm, config, seed=seed)
