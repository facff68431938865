"""One learning agent per algorithm, shared by the lab and the daemon: propose → observe → learn.

Per trial: `propose()` draws the flown waypoints (eq. 8) and names each node's power policy
(eq. 13); the world flies it and returns a `TourReport`; `observe()` scores it (eq. 7), steps PGRL
at the end of each epoch (eqs. 5-6), and, for the meta algorithms, steps the metapolicy after the
other trials (§V-D) and records the μ-trajectory; `end_run()` updates Θ by G(PO)MDP (eq. 21) and
smooths Autodetect's quality (§V-E).

Choices where the paper is silent (all documented in the module docstrings they touch):

- On an epoch's last trial the PGRL step IS that trial's μ-action (no metapolicy step on top); it
  enters the μ-trajectory as its direction Δ∇θ/|Δ∇θ|, the unit length the applied metapolicy
  steps are also normalised from (only a μ-action's direction reaches θ). Two calibration knobs
  (default off, docs/MODEL.md "Learner calibration"): ``meta_step_normalised = False`` applies
  α_e·u_μ instead (the perceptron's magnitude reaches θ), and ``meta_rt_scale_db`` multiplies the
  applied R_T component (P_target is a fraction, R_T in dB: one common length moves R_T by
  ≤ α_e dB per trial).
- Several nodes: every node gets its own μ-draw in the shared state s_μ = d/d_max; the joint
  μ-policy is the product over nodes, so its eligibility is the per-node sum. Each node's step is
  rescaled to α_e separately, like its PGRL step. Autodetect scores each node's PGRL step.
- `propose()` is idempotent until `observe()` takes a non-aborted report: an aborted trial is
  retried with the very same proposal and no rng draw, and a restored agent re-proposes it.
  `discard()` instead drops the pending proposal unlearned (a tour the autopilot cut short at
  d_hardmax would abort again if flown again): the next `propose()` is a fresh draw.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ferry_gcs.learning.config import LearnerConfig, saved_config
from ferry_gcs.learning.exploit import mean_policy
from ferry_gcs.learning.learners import autodetect, metalearner, reinforce
from ferry_gcs.learning.policies.waypoint import sample_waypoints
from ferry_gcs.learning.records import (
    Algorithm,
    ProblemInfo,
    Rows,
    RunUpdate,
    TrialUpdate,
    observed_problem,
    rows,
    xy_pairs,
)
from ferry_gcs.learning.reward import tour_reward
from ferry_gcs.learning.run_state import MuStep, OpenMuStep, PendingDraw, RunState
from ferry_gcs.learning.trial import PowerParams, Proposal, TourReport
from ferry_gcs.learning.types import FloatArray

__all__ = ["Agent", "make_agent"]

_STATE_VERSION = 1
_META = {Algorithm.PGRL_MU, Algorithm.AUTODETECT, Algorithm.TRANSFER}
_GATED = {Algorithm.AUTODETECT, Algorithm.TRANSFER}
_LEARNS_POWER = {Algorithm.PGRL} | _META
_LEARNS_WAYPOINTS = {Algorithm.HALF_POWER, Algorithm.PGRL} | _META


def make_agent(
    algorithm: str, config: LearnerConfig, *, seed: int | np.random.SeedSequence
) -> Agent:
    """A fresh agent for one experiment (its metapolicy starts at 0, or eq. 22 for transfer).

    Parameters
    ----------
    algorithm : str
        One of `Algorithm`: reference, half-power, pgrl, pgrl-mu, autodetect, transfer.
    config : LearnerConfig
        Hyperparameters (a mission's ``learner:`` section).
    seed : int or numpy.random.SeedSequence
        Spawns the agent's two streams: exploration (eqs. 8, 17 draws of the base policy) and meta
        (metapolicy draws), so adding draws to one never shifts the other.
    """
    try:
        algo = Algorithm(algorithm)
    except ValueError:
        raise ValueError(
            f"unknown algorithm {algorithm!r}; one of {', '.join(a.value for a in Algorithm)}"
        ) from None
    seq = seed if isinstance(seed, np.random.SeedSequence) else np.random.SeedSequence(seed)
    explore, meta = (np.random.Generator(np.random.PCG64(s)) for s in seq.spawn(2))
    transfer = algo is Algorithm.TRANSFER
    theta_meta = metalearner.TRANSFER_THETA.copy() if transfer else np.zeros((2, 2))
    quality = config.transfer_quality_init if transfer else 0.0
    return Agent(algo, config, explore=explore, meta=meta, theta_meta=theta_meta, quality=quality)


@dataclass(frozen=True, slots=True)
class _Learned:
    """What one observed trial did to the learner (the defaults: an aborted, unlearned one)."""

    reward: float | None = None
    metareward: float | None = None
    epoch_step: bool = False
    pgrl_step: FloatArray | None = None
    meta_step: FloatArray | None = None
    scores: tuple[int, ...] = ()


class Agent:
    """The learner of one algorithm across the runs of an experiment (see module docstring)."""

    def __init__(
        self,
        algorithm: Algorithm,
        config: LearnerConfig,
        *,
        explore: np.random.Generator,
        meta: np.random.Generator,
        theta_meta: FloatArray,
        quality: float,
    ) -> None:
        self.algorithm = Algorithm(algorithm)
        self.config = config
        self._explore = explore
        self._meta = meta
        self._theta_meta = np.array(theta_meta, dtype=np.float64)
        self._quality = float(quality)
        self._runs = 0
        self._run: RunState | None = None
        self._bounds: tuple[LearnerConfig | None, FloatArray, FloatArray] = (
            None,
            np.zeros(2),
            np.zeros(2),
        )
        """θ_p's box (lower, upper) of the config it was made for (`_project_power`)."""
        self._powers: tuple[LearnerConfig | None, Rows, tuple[PowerParams, ...]] = (None, (), ())
        """Power policies of the proposal and the (config, θ_p) made for (`_power_params`)."""

    # -- read-only views ------------------------------------------------------------------------
    @property
    def theta_meta(self) -> FloatArray:
        """Θ, shape (2, 2): row 0 weights, row 1 biases; columns P_target, R_T."""
        return self._theta_meta.copy()

    @property
    def quality(self) -> float:
        """Smoothed Autodetect quality q."""
        return self._quality

    @property
    def theta_waypoints_m(self) -> FloatArray:
        """θ_w of the current run, (n, 2) in tour order [m]."""
        return np.array(self._active().theta_w, dtype=np.float64)

    @property
    def theta_power(self) -> FloatArray:
        """θ_p of the current run, (n_nodes, 2) in mission order: [P_target [-], R_T [dB]]."""
        return np.array(self._active().theta_p, dtype=np.float64)

    @property
    def steering(self) -> bool:
        """Whether the metapolicy steers the current run."""
        return bool(self._active().steering)

    # -- the protocol -----------------------------------------------------------------------------
    def start_run(self, problem: ProblemInfo) -> None:
        """Begin a run on a new problem: re-initialise the base policies, keep Θ and q.

        An unfinished previous run is ended first (its G(PO)MDP update is applied).
        """
        if self._run is not None:
            self.end_run()
        cfg = self.config
        n_nodes = len(problem.node_ids)
        steering = self.algorithm is Algorithm.PGRL_MU or (
            self.algorithm in _GATED and self._quality > cfg.quality_threshold
        )
        tau = autodetect.resolve_tau(
            cfg.autodetect_tau, cfg.autodetect_tau_factor, problem.reference_energy_j
        )
        rt_init_db = self._transfers_own(cfg.rt_init_db, cfg.transfer_rt_init_db)
        self._runs += 1
        self._run = RunState(
            problem=problem,
            steering=steering,
            tau=tau,
            trial=0,
            theta_w=rows(problem.initial_waypoints_m),
            theta_p=rows(np.tile([cfg.p_target_init_frac, rt_init_db], (n_nodes, 1))),
        )

    def _transfers_own(self, value: float, transfer_value: float | None) -> float:
        """``transfer_value`` for Transfer when it is set (a ``transfer_*`` setting), else
        ``value``: the one rule for every setting Transfer may have of its own."""
        if self.algorithm is Algorithm.TRANSFER and transfer_value is not None:
            return transfer_value
        return value

    def propose(self) -> Proposal:
        """The next tour to fly; the same one again until a non-aborted report or `discard()`."""
        run = self._active()
        if run.pending is None:
            theta_w = np.array(run.theta_w, dtype=np.float64)
            if self.algorithm in _LEARNS_WAYPOINTS:
                draw = sample_waypoints(theta_w, self.config.waypoint_sigma_m, rng=self._explore)
                u_m, grad = draw.u_m, draw.grad_log_prob
            else:
                u_m, grad = theta_w, np.zeros_like(theta_w)
            run = self._run = run.evolve(
                pending=PendingDraw(u_m=rows(u_m), grad_w=tuple(grad.ravel().tolist()))
            )
        assert run.pending is not None
        return Proposal(
            waypoints_m=xy_pairs(run.pending.u_m),
            power=self._power_params(run),
            learning_autopilot=self.algorithm is not Algorithm.REFERENCE,
        )

    def greedy_proposal(self) -> Proposal:
        """The current run's learned mean policy, for an exploit tour (beyond the paper).

        Waypoints θ_w as learned (no eq. 8 draw) and each node's power policy θ_p with σ = 0
        (eq. 13 without exploration: u = clip(P_target·sigmoid, 0, 1)); Reference and
        Half-power keep their fixed power. Draws nothing and changes nothing: the pending
        proposal and every rng stream stay as they were.
        """
        run = self._active()
        return mean_policy(self.algorithm, self.config, run.theta_w, run.theta_p, run.recent)

    def observe(self, report: TourReport) -> TrialUpdate:
        """Learn from the report of the pending proposal (nothing is learned if it was aborted)."""
        before = self._active()
        learned = self._learn(report)
        return self._update(before, self._active(), report, learned)

    def learn(self, report: TourReport) -> None:
        """`observe` without its `TrialUpdate` record: the same learning, for callers that keep
        no per-trial record (the lab's job, millions of trials)."""
        self._learn(report)

    def _learn(self, report: TourReport) -> _Learned:
        before = self._active()
        problem = observed_problem(before.problem, before.pending is not None, len(report.nodes))
        if report.aborted:
            return _Learned()
        assert before.pending is not None
        r = tour_reward(report, problem.d_max_m, rho=self.config.rho, phi=problem.node_weights)
        _require_finite(report, r)
        # The trial's changes to the RunState, made in one replace (the μ-step's credit, the
        # epoch entry or the epoch's PGRL step, the metapolicy step, the cleared proposal).
        changes, metareward, scores = self._close_open_step(before, r)
        trial = before.trial + 1
        epoch_w = (*before.epoch_w, before.pending.grad_w)
        epoch_p = (*before.epoch_p, tuple(tuple(n.eligibility) for n in report.nodes))
        epoch_r = (*before.epoch_r, r)
        s_mu = report.length_m / problem.d_max_m
        # The exploit margin's window: this tour's s_μ and the θ_p it flew (exploit.py).
        recent = (*before.recent, (s_mu, before.theta_p))[-self.config.exploit_window :]
        pgrl_step = meta_step = None
        epoch_step = len(epoch_r) >= self.config.trials_per_epoch
        if epoch_step:
            pgrl_step = self._pgrl_step(before, changes, trial, epoch_w, epoch_p, epoch_r, s_mu)
        else:
            changes.update(epoch_w=epoch_w, epoch_p=epoch_p, epoch_r=epoch_r)
            if before.steering:
                meta_step = self._meta_step(before, changes, s_mu)
        self._run = before.evolve(
            **changes, trial=trial, prev_reward=r, pending=None, recent=recent
        )
        return _Learned(
            reward=r,
            metareward=metareward,
            epoch_step=epoch_step,
            pgrl_step=pgrl_step,
            meta_step=meta_step,
            scores=scores,
        )

    def discard(self) -> None:
        """Drop the pending proposal WITHOUT learning: the next `propose()` draws a new tour.

        No reward, no eligibility and no epoch entry are recorded and the trial counter stays:
        the discarded tour leaves only its exploration draw consumed from the rng stream.
        """
        run = self._active()
        if run.pending is None:
            raise ValueError("discard() needs a pending proposal: call propose() first")
        self._run = run.evolve(pending=None)

    def end_run(self) -> RunUpdate:
        """Close the run: G(PO)MDP step of Θ (meta algorithms) and quality smoothing."""
        run = self._active()
        cfg = self.config
        theta_before = self._theta_meta.copy()
        steps = run.mu_steps
        if self.algorithm in _META and steps:
            grads = [
                metalearner.meta_grad_log_prob(
                    self._theta_meta, st.s_mu, np.array(st.u), cfg.meta_sigma
                )
                for st in steps
            ]
            g = metalearner.gpomdp_gradient(
                np.array(grads),
                np.array([st.r_mu for st in steps]),
                gamma=cfg.meta_gamma,
                window=cfg.meta_window,
            )
            self._theta_meta = metalearner.meta_update(
                self._theta_meta,
                g,
                rule=cfg.meta_step_rule,
                step=cfg.meta_step,
                s_mu=np.array([st.s_mu for st in steps]),
                n_actions=np.array([len(st.u) for st in steps]),
                sigma=cfg.meta_sigma,
                ridge=cfg.meta_fisher_ridge,
            )
        q_run = autodetect.run_quality(list(run.scores))
        if self.algorithm in _META:
            quality = autodetect.smooth_quality(self._quality, q_run, cfg.quality_smoothing)
            if (
                cfg.transfer_freeze_on_quality_drop
                and self.algorithm is Algorithm.TRANSFER
                and quality < self._quality
            ):
                # The monitor scored the transferred Θ worse on this run: keep it (docs/MODEL.md
                # "Transfer that stays safe").
                self._theta_meta = theta_before
            self._quality = quality
        self._run = None
        return RunUpdate(
            run=self._runs,
            trials=run.trial,
            mu_steps=len(steps),
            theta_meta_before=rows(theta_before),
            theta_meta_after=rows(self._theta_meta),
            run_quality=q_run,
            n_scores=len(run.scores),
            quality=self._quality,
        )

    # -- persistence ------------------------------------------------------------------------------
    def state(self) -> dict[str, Any]:
        """Everything needed to continue bit-for-bit: JSON-able (json's ±Infinity aside)."""
        return {
            "version": _STATE_VERSION,
            "algorithm": self.algorithm.value,
            "config": _jsonable(dataclasses.asdict(self.config)),
            "rng": {
                "explore": self._explore.bit_generator.state,
                "meta": self._meta.bit_generator.state,
            },
            "theta_meta": [list(r) for r in rows(self._theta_meta)],
            "quality": self._quality,
            "runs": self._runs,
            "run": None if self._run is None else self._run.to_dict(),
        }

    @classmethod
    def from_state(cls, d: dict[str, Any]) -> Agent:
        """Inverse of `state` (also after a json.dumps/json.loads round-trip)."""
        if d.get("version") != _STATE_VERSION:
            raise ValueError(f"agent state version {d.get('version')!r}, expected {_STATE_VERSION}")
        cfg = saved_config(d["config"])
        explore, meta = (_generator(d["rng"][k]) for k in ("explore", "meta"))
        agent = cls(
            Algorithm(d["algorithm"]),
            cfg,
            explore=explore,
            meta=meta,
            theta_meta=np.array(d["theta_meta"], dtype=np.float64),
            quality=d["quality"],
        )
        agent._runs = int(d["runs"])
        if d["run"] is not None:
            agent._run = RunState.from_dict(d["run"])
        return agent

    # -- internals --------------------------------------------------------------------------------
    def _active(self) -> RunState:
        if self._run is None:
            raise ValueError("no run in progress: call start_run(problem) first")
        return self._run

    def _power_params(self, run: RunState) -> tuple[PowerParams, ...]:
        # Made again only when θ_p (a new tuple after every step) or the config changed: every
        # lane proposes once per trial, and θ_p stays put for most of them (the cache holds
        # the θ_p it was made for, so `is` cannot meet a recycled id).
        cfg = self.config
        if self._powers[0] is cfg and self._powers[1] is run.theta_p:
            return self._powers[2]
        phi = cfg.power_phi_per_db
        if self.algorithm is Algorithm.REFERENCE:
            fixed = PowerParams(p_target_frac=1.0, rt_db=-math.inf, sigma_frac=0.0, phi_per_db=phi)
            powers = (fixed,) * len(run.theta_p)
        elif self.algorithm is Algorithm.HALF_POWER:
            fixed = PowerParams(
                p_target_frac=cfg.half_power_frac, rt_db=-math.inf, sigma_frac=0.0, phi_per_db=phi
            )
            powers = (fixed,) * len(run.theta_p)
        else:
            powers = tuple(
                PowerParams(
                    p_target_frac=p, rt_db=rt, sigma_frac=cfg.power_sigma_frac, phi_per_db=phi
                )
                for p, rt in run.theta_p
            )
        self._powers = (cfg, run.theta_p, powers)
        return powers

    def _power_step(self, s_mu: float) -> float:
        """α_e after a tour of s_μ = d/d_max: constant, or shrunk on the approach to the cliff.

        With the cliff width w > 0 (``power_cliff_width``; Transfer's own
        ``transfer_cliff_width`` unless that is None) a tour that ended short of d_max
        (s_μ < 1) gives α_e·clip((1 − s_μ)/w, ``power_cliff_floor``, 1); after an overrun
        (s_μ ≥ 1) the full α_e (docs/MODEL.md "A base power policy that can hold the cliff",
        "Transfer that stays safe").
        """
        cfg = self.config
        width = self._transfers_own(cfg.power_cliff_width, cfg.transfer_cliff_width)
        if width <= 0.0 or s_mu >= 1.0:
            return cfg.power_step
        shrink = min(1.0, max(cfg.power_cliff_floor, (1.0 - s_mu) / width))
        return cfg.power_step * shrink

    def _project_power(self, theta_p: FloatArray) -> FloatArray:
        cfg = self.config
        if self._bounds[0] is not cfg:
            lo = np.array([cfg.p_target_bounds[0], cfg.rt_bounds_db[0]])
            hi = np.array([cfg.p_target_bounds[1], cfg.rt_bounds_db[1]])
            self._bounds = (cfg, lo, hi)
        return reinforce.project(theta_p, self._bounds[1], self._bounds[2])

    def _pgrl_step(
        self,
        run: RunState,
        changes: dict[str, Any],
        trial: int,
        epoch_w: tuple[tuple[float, ...], ...],
        epoch_p: tuple[Rows, ...],
        epoch_r: tuple[float, ...],
        s_mu: float,
    ) -> FloatArray | None:
        """End of an epoch: eq. (5) → eq. (6) for waypoints and each node's power vector, into
        ``changes`` (the epoch closes; the μ-step credited before it leaves none open)."""
        cfg = self.config
        rewards = np.array(epoch_r)
        theta_w, theta_p, open_step = run.theta_w, run.theta_p, None
        if self.algorithm in _LEARNS_WAYPOINTS:
            g_w = reinforce.reinforce_gradient(np.array(epoch_w), rewards).gradient
            alpha_w = cfg.waypoint_step_m * cfg.waypoint_step_decay**trial
            flat_w = np.array(run.theta_w).ravel()
            theta_w = rows(reinforce.ascend(flat_w, g_w, step_size=alpha_w).reshape(-1, 2))
        step = None
        if self.algorithm in _LEARNS_POWER:
            g_p = reinforce.reinforce_gradient(np.array(epoch_p), rewards).gradient
            step = metalearner.scale_to_length(g_p, self._power_step(s_mu))  # eq. (6) per node
            theta_p = rows(self._project_power(np.array(run.theta_p) + step))
            if self.algorithm in _META:
                open_step = self._pgrl_mu_step(s_mu, step)
        changes.update(
            theta_w=theta_w,
            theta_p=theta_p,
            open_step=open_step,
            epoch_w=(),
            epoch_p=(),
            epoch_r=(),
        )
        return step

    def _pgrl_mu_step(self, s_mu: float, step: FloatArray) -> OpenMuStep | None:
        """§V-D: the PGRL step enters the μ-trajectory as a μ-action; §V-E compares it.
        None when no node's θ_p moved."""
        norms = metalearner.row_norms(step)
        moved = norms[:, 0] > 0.0
        if not moved.any():
            return None
        u = step[moved] / norms[moved]
        proposal = metalearner.metapolicy_mean(self._theta_meta, s_mu)
        deltas = [autodetect.unsigned_angle_rad(row, proposal) for row in u]
        return OpenMuStep(s_mu=s_mu, u=rows(u), deltas=tuple(x for x in deltas if x is not None))

    def _meta_step(self, run: RunState, changes: dict[str, Any], s_mu: float) -> FloatArray:
        """§V-D: a metapolicy draw per node, applied rescaled to length α_e (into ``changes``)."""
        n_nodes = len(run.theta_p)
        u = metalearner.sample_meta_action(
            self._theta_meta, s_mu, self.config.meta_sigma, n_nodes, rng=self._meta
        )
        alpha_e = self._power_step(s_mu)
        if self.config.meta_step_normalised:
            step = metalearner.scale_to_length(u, alpha_e)
        else:
            step = alpha_e * u
        scaled: FloatArray = step * np.array([1.0, self.config.meta_rt_scale_db])
        theta_p = rows(self._project_power(np.array(run.theta_p) + scaled))
        changes.update(theta_p=theta_p, open_step=OpenMuStep(s_mu=s_mu, u=rows(u), deltas=()))
        return scaled

    def _close_open_step(
        self, run: RunState, r: float
    ) -> tuple[dict[str, Any], float | None, tuple[int, ...]]:
        """Credit the previous μ-step with r_μ = r − r_prev (eq. 20) and score it (§V-E):
        the RunState fields that change, r_μ and the scores."""
        open_step = run.open_step
        if open_step is None:
            return {}, None, ()
        assert run.prev_reward is not None
        r_mu = r - run.prev_reward
        scores = tuple(
            s
            for s in (autodetect.score(dlt, r_mu, run.tau) for dlt in open_step.deltas)
            if s is not None
        )
        return (
            {
                "mu_steps": (*run.mu_steps, MuStep(s_mu=open_step.s_mu, u=open_step.u, r_mu=r_mu)),
                "scores": (*run.scores, *scores),
                "open_step": None,
            },
            r_mu,
            scores,
        )

    def _update(
        self, before: RunState, after: RunState, report: TourReport, learned: _Learned
    ) -> TrialUpdate:
        return TrialUpdate(
            run=self._runs,
            trial=after.trial + (1 if report.aborted else 0),
            tour_id=report.tour_id,
            aborted=report.aborted,
            reward=learned.reward,
            metareward=learned.metareward,
            epoch_step=learned.epoch_step,
            theta_waypoints_before_m=before.theta_w,
            theta_waypoints_after_m=after.theta_w,
            theta_power_before=before.theta_p,
            theta_power_after=after.theta_p,
            pgrl_power_step=None if learned.pgrl_step is None else rows(learned.pgrl_step),
            meta_step=None if learned.meta_step is None else rows(learned.meta_step),
            scores=learned.scores,
            quality=self._quality,
            steering=bool(after.steering),
        )


def _generator(state: dict[str, Any]) -> np.random.Generator:
    if state.get("bit_generator") != "PCG64":
        raise ValueError(f"unsupported bit generator {state.get('bit_generator')!r}")
    bit_gen = np.random.PCG64()
    bit_gen.state = state  # type: ignore[assignment]  # numpy types it as its TypedDict
    return np.random.Generator(bit_gen)


def _jsonable(x: Any) -> Any:
    """Tuples → lists, recursively (so state() == json.loads(json.dumps(state())))."""
    if isinstance(x, dict):
        return {k: _jsonable(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_jsonable(v) for v in x]
    return x


def _require_finite(report: TourReport, reward: float) -> None:
    # A non-finite reward, length or eligibility would turn θ into NaN for good (and eq. 7's
    # max(0, NaN - d_max) is 0: a NaN length alone leaves the reward finite). The ground
    # station refuses such reports before they get here (daemon.plausibility), so one arriving
    # is a bug in the caller, not a fault of the vehicle: refuse it loudly, learn nothing.
    bad = [
        f"node {j} eligibility {tuple(n.eligibility)!r}"
        for j, n in enumerate(report.nodes)
        if not all(math.isfinite(e) for e in n.eligibility)
    ]
    if not math.isfinite(report.length_m):
        bad.insert(0, f"length_m {report.length_m!r}")
    if not math.isfinite(reward):
        bad.insert(
            0,
            f"reward {reward!r} (length {report.length_m!r}, energies "
            f"{[n.energy_j for n in report.nodes]!r})",
        )
    if bad:
        raise ValueError(
            f"tour {report.tour_id}: non-finite {bad[0]}: refusing to learn "
            "from it (reports must pass the plausibility check first)"
        )
