"""One job of a lab run: a group of experiments, every algorithm, flown in lock-step.

Per run, every experiment of the job draws a fresh problem and flies its Reference tour once (one
batch, recorded, for d_max = factor × length, the Reference energy and the oracle). Then per trial
step ONE ``fly_tours`` batch holds every (experiment, algorithm) lane: each agent proposes, the
batch flies, each agent observes. The last trial of each run is recorded for the Shannon
efficiency. Agents live for the whole experiment (the metapolicy carries across runs).

Streams (results depend only on the seed, never on how experiments are spread over jobs):
``SeedSequence(seed).spawn(E)[e]`` → (problems, learners, flights). Run r's problem comes from
``problems.spawn(R)[r]``, so every algorithm sees the same problems; algorithm a's agent seed and
flight stream are child ``LAB_ALGORITHM_ORDER.index(a)`` of learners / flights, so an algorithm's
numbers do not depend on which others are compared; the Reference tours use the last flights child.

Every tour gets a FRESH generator, the next ``spawn(1)`` child of its lane's flight stream. A
``fly_tours`` lane's draws never depend on the other lanes, but how far it advances its generator
does (it refills its uniform block while the batch is still flying), so a generator carried from
one batch into the next would make the following tours depend on the batch's composition. The
children are seeded in bulk (``seeding.py``: the very states ``PCG64(stream.spawn(1)[0])`` starts
in, written into one reused generator per lane), which is what keeps that affordable.

Deterministic lanes fly once per run. A plan with σ = 0 for every node draws nothing: its tour is
a function of (world, plan) alone. Reference proposes the same such plan on every trial of a run
(waypoints at the assumed positions, full power; Half-power has σ = 0 too but explores its
waypoints), so a lane whose plan is identical (``==`` in every field) to a deterministic one it
flew earlier in the run reuses that tour's outcome instead of flying it again: the same numbers,
one lane in five fewer per batch (one in six with cma-es). Within a run the plan is a function of
the proposal (the tour order and d_max are the run's), so equal proposals are compared. The
lane's flight stream still passes over its child, so every later random tour gets the generator
it would have had. The last trial of a run flies every lane (its trajectories are recorded).

Exploit lanes (beyond the paper): after a run's last trial, before Θ's update, every agent's
learned mean policy (``greedy_proposal``: waypoints and power policy without exploration noise)
flies once more on the run's problem in its own batch; it learns nothing and draws from no
learner or flight stream, so every other number is the same with or without it.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from ferry_gcs.experiments import lanes, optimum, seeding
from ferry_gcs.experiments.cmaes import LAB_ALGORITHM_ORDER, CmaesAgent, make_lab_agent
from ferry_gcs.experiments.protocols import Protocol, lane_config, lane_radio, split_variant
from ferry_gcs.experiments.results import ExperimentRecord, SampleTour
from ferry_gcs.learning import Agent, Proposal
from sitl_sim.core import RadioSpec, TourBatch, TourOutcome, TourPlan, World, fly_tours
from sitl_sim.core.problems import Problem, generate_problem

__all__ = ["JobSpec", "experiment_streams", "run_job"]

Progress = Callable[[int], None]
"""Called with the number of experiment-trials just completed."""


@dataclass(frozen=True, slots=True, kw_only=True)
class JobSpec:
    """What one job computes (picklable: it crosses to spawned worker processes)."""

    protocol: Protocol
    seed: int
    n_experiments: int
    """E of the whole lab run (fixes every experiment's seed)."""
    experiments: tuple[int, ...]
    """The experiment indices of this job."""
    n_runs: int
    n_trials: int
    search_runs: int = 1
    """Runs per experiment (the first ones) whose problem gets the best-policy search."""
    reuse_deterministic: bool = True
    """Reuse a deterministic lane's tour within a run (module docstring); False flies every lane
    every trial (the same numbers, slower: the tests compare the two)."""


@dataclass(slots=True)
class _Streams:
    problems: list[np.random.SeedSequence]
    learners: list[np.random.SeedSequence]
    flights: list[np.random.SeedSequence]
    reference: np.random.SeedSequence


def experiment_streams(seed: int, n_experiments: int, e: int, n_runs: int) -> _Streams:
    """The seed tree of experiment ``e`` (see the module docstring)."""
    problems, learners, flights = np.random.SeedSequence(seed).spawn(n_experiments)[e].spawn(3)
    n = len(LAB_ALGORITHM_ORDER)
    fly = flights.spawn(n + 1)
    return _Streams(
        problems=problems.spawn(n_runs),
        learners=learners.spawn(n),
        flights=fly[:n],
        reference=fly[n],
    )


def _copy(stream: np.random.SeedSequence) -> np.random.SeedSequence:
    """The same seed with no child spawned yet (its children equal the original's)."""
    return np.random.SeedSequence(
        stream.entropy, spawn_key=stream.spawn_key, pool_size=stream.pool_size
    )


def _generator() -> np.random.Generator:
    """A lane's tour generator; ``seeding.reseed`` puts it in each tour's fresh state."""
    return np.random.Generator(np.random.PCG64(0))


class _Experiment:
    """One experiment's agents, generators and output buffers."""

    def __init__(self, spec: JobSpec, e: int) -> None:
        p = spec.protocol
        self.index = e
        self.streams = experiment_streams(spec.seed, spec.n_experiments, e, spec.n_runs)
        # A variant lane (ALGO/VARIANT) takes its base algorithm's streams (protocols.VARIANTS).
        idx = [LAB_ALGORITHM_ORDER.index(split_variant(a)[0]) for a in p.algorithms]
        # Each lane spawns from its OWN copy of the stream, so a variant never shifts its base.
        self.agents: list[Agent | CmaesAgent] = [
            make_lab_agent(
                split_variant(a)[0], lane_config(p.config, a), seed=_copy(self.streams.learners[i])
            )
            for a, i in zip(p.algorithms, idx, strict=True)
        ]
        # Each lane counts its own children (a variant never shifts its base here either).
        self.algorithms = p.algorithms
        self.worlds: list[World] = []
        """Per lane, the run's world as that lane flies it (`new_problem`)."""
        self.flight_seeds = [seeding.ChildSeeds(self.streams.flights[i]) for i in idx]
        self.generators = [_generator() for _ in idx]
        self.reference_seeds = seeding.ChildSeeds(self.streams.reference)
        self.reference_generator = _generator()
        shape = (len(p.algorithms), spec.n_runs, spec.n_trials)
        self.energy_j, self.length_m = np.zeros(shape), np.zeros(shape)
        self.quality = np.zeros(shape[:2])
        self.theta_meta = np.zeros((*shape[:2], 2, 2))
        self.shannon = np.zeros(shape[:2])
        self.exploit_energy_j, self.exploit_length_m = np.zeros(shape[:2]), np.zeros(shape[:2])
        runs = spec.n_runs
        self.ref_energy_j, self.ref_length_m, self.d_max_m = (np.zeros(runs) for _ in range(3))
        self.per_bit_j, self.flight_time_j, self.oracle_ref_j = (np.zeros(runs) for _ in range(3))
        self.best_j, self.best_length_m = np.full(runs, np.nan), np.full(runs, np.nan)
        self.samples: tuple[SampleTour, ...] = ()
        self._problem: Problem | None = None
        self.order: tuple[int, ...] = ()
        self.served = lanes.served_order(())
        """``order`` as the array every plan of the run shares."""
        self.flown: dict[int, tuple[Proposal, TourOutcome]] = {}
        """Per algorithm slot, the deterministic tour it flew this run (module docstring)."""

    @property
    def problem(self) -> Problem:
        """The current run's problem."""
        if self._problem is None:
            raise RuntimeError("no run started")
        return self._problem

    def new_problem(self, preset: str, r: int, radio: RadioSpec | None = None) -> None:
        """Draw run r's problem from its own stream (the same for every algorithm)."""
        rng = np.random.Generator(np.random.PCG64(self.streams.problems[r]))
        problem = generate_problem(preset, rng=rng)
        if radio is not None:
            problem = dataclasses.replace(
                problem, world=dataclasses.replace(problem.world, radio=radio)
            )
        self._problem = problem
        # A variant lane may fly its own radio (protocols.VARIANT_RADIO): its world, per lane.
        radios = [lane_radio(problem.world.radio, a) for a in self.algorithms]
        self.worlds = [
            problem.world if rad is problem.world.radio
            else dataclasses.replace(problem.world, radio=rad)
            for rad in radios
        ]  # fmt: skip
        self.order = lanes.tour_order(self._problem)
        self.served = lanes.served_order(self.order)
        self.flown = {}

    def record(self) -> ExperimentRecord:
        return ExperimentRecord(
            index=self.index, energy_j=self.energy_j, length_m=self.length_m,
            reference_energy_j=self.ref_energy_j, reference_length_m=self.ref_length_m,
            d_max_m=self.d_max_m, quality=self.quality, theta_meta=self.theta_meta,
            shannon_efficiency=self.shannon, per_bit_bound_j=self.per_bit_j,
            flight_time_bound_j=self.flight_time_j, oracle_reference_j=self.oracle_ref_j,
            best_policy_j=self.best_j, best_policy_length_m=self.best_length_m,
            exploit_energy_j=self.exploit_energy_j, exploit_length_m=self.exploit_length_m,
            samples=self.samples)  # fmt: skip


def _start_runs(exps: list[_Experiment], spec: JobSpec, r: int) -> None:
    """New problems, their Reference tours (one batch), bounds, and start_run for every agent."""
    for x in exps:
        x.new_problem(spec.protocol.preset, r, spec.protocol.radio)
    worlds = [x.problem.world for x in exps]
    rngs = [x.reference_generator for x in exps]
    seeding.reseed([x.reference_seeds for x in exps], rngs)
    ref = fly_tours(worlds, [lanes.reference_plan(x.problem) for x in exps], rngs, record=True)
    assert ref.trajectories is not None
    oracle = optimum.oracle_energy_j(ref.trajectories, worlds)
    for i, x in enumerate(exps):
        e_ref = float(ref.energy_j[i].sum())
        d_max = spec.protocol.reference_factor * float(ref.length_m[i])
        x.ref_energy_j[r], x.ref_length_m[r], x.d_max_m[r] = e_ref, ref.length_m[i], d_max
        x.per_bit_j[r], x.flight_time_j[r] = optimum.analytic_bounds_j(worlds[i], d_max)
        x.oracle_ref_j[r] = oracle[i]
        if r < spec.search_runs:
            best = optimum.best_policy_energy(x.problem, d_max)
            x.best_j[r], x.best_length_m[r] = best.energy_j, best.length_m
        info = lanes.problem_info(x.problem, d_max_m=d_max, reference_energy_j=e_ref)
        for agent in x.agents:
            agent.start_run(info)


def _deterministic(proposal: Proposal) -> bool:
    """The tour draws nothing (σ = 0 for every node): it depends on (world, plan) only."""
    return not any(p.sigma_frac > 0.0 for p in proposal.power)


def _fly_trial(exps: list[_Experiment], spec: JobSpec, r: int, t: int) -> None:
    """Trial t of run r for every lane: propose, fly one batch (repeats reused), observe."""
    last = t == spec.n_trials - 1
    reuse = spec.reuse_deterministic and not last
    worlds, plans, rngs, seeds, reqs = [], [], [], [], []
    slots: list[tuple[_Experiment, int, Proposal, TourPlan | None]] = []
    kept: dict[int, TourOutcome] = {}
    for x in exps:
        req = [n.req_bits for n in x.problem.world.nodes]
        for a, agent in enumerate(x.agents):
            world = x.worlds[a]
            proposal = agent.propose()
            before = x.flown.get(a)
            plan = None
            if reuse and before is not None and before[0] == proposal:
                # Keep the stream's child count: later random tours get their usual generator.
                x.flight_seeds[a].skip()
                kept[len(slots)] = before[1]
            else:
                plan = lanes.plan_from_proposal(proposal, x.served, d_max_m=float(x.d_max_m[r]))
                worlds.append(world)
                plans.append(plan)
                rngs.append(x.generators[a])
                seeds.append(x.flight_seeds[a])
            reqs.append(req)
            slots.append((x, a, proposal, plan))
    seeding.reseed(seeds, rngs)
    flown = fly_tours(worlds, plans, rngs, record=last) if worlds else None
    batch = _merge(len(slots), kept, flown)
    tour_id = r * spec.n_trials + t
    for i, ((x, a, proposal, _), report) in enumerate(
        zip(slots, lanes.reports(batch, reqs, [tour_id] * len(slots)), strict=True)
    ):
        if report.aborted:
            raise RuntimeError(f"experiment {x.index}: tour {tour_id} aborted (no d_hardmax set)")
        x.agents[a].learn(report)
        if i not in kept and _deterministic(proposal):
            x.flown[a] = (proposal, batch.lane(i))
    energy = batch.energy_j.sum(axis=1)
    for i, (x, a, _, _) in enumerate(slots):
        x.energy_j[a, r, t], x.length_m[a, r, t] = energy[i], batch.length_m[i]
    if last:
        # The last trial flies every lane: every plan is there.
        flown_plans = [p for *_, p in slots if p is not None]
        _record_last_trial(
            exps, [(x, a) for x, a, *_ in slots], batch, flown_plans, energy, spec, r
        )


def _merge(n_lanes: int, kept: dict[int, TourOutcome], flown: TourBatch | None) -> TourBatch:
    """The trial's batch in slot order: reused outcomes at ``kept``, ``flown`` lanes elsewhere."""
    if not kept:
        assert flown is not None
        return flown
    if flown is None:
        return _stack([kept[i] for i in range(n_lanes)])
    fresh = np.array([i for i in range(n_lanes) if i not in kept], dtype=np.intp)
    reused = np.array(list(kept), dtype=np.intp)
    rows = _stack(list(kept.values()))

    def col(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        out = np.empty((n_lanes, *a.shape[1:]), dtype=a.dtype)
        out[fresh], out[reused] = a, b
        return out

    return TourBatch(
        length_m=col(flown.length_m, rows.length_m),
        duration_s=col(flown.duration_s, rows.duration_s),
        steps=col(flown.steps, rows.steps),
        energy_j=col(flown.energy_j, rows.energy_j),
        delivered_bits=col(flown.delivered_bits, rows.delivered_bits),
        eligibility=col(flown.eligibility, rows.eligibility),
        failsafe=col(flown.failsafe, rows.failsafe),
        aborted=col(flown.aborted, rows.aborted),
        reached_end=col(flown.reached_end, rows.reached_end),
    )


def _stack(rows: Sequence[TourOutcome]) -> TourBatch:
    return TourBatch(
        length_m=np.array([o.length_m for o in rows]),
        duration_s=np.array([o.duration_s for o in rows]),
        steps=np.array([o.steps for o in rows], dtype=np.intp),
        energy_j=np.stack([o.energy_j for o in rows]),
        delivered_bits=np.stack([o.delivered_bits for o in rows]),
        eligibility=np.stack([o.eligibility for o in rows]),
        failsafe=np.array([o.failsafe for o in rows]),
        aborted=np.array([o.aborted for o in rows]),
        reached_end=np.array([o.reached_end for o in rows]),
    )


def _record_last_trial(
    exps: list[_Experiment],
    slots: Sequence[tuple[_Experiment, int]],
    batch: TourBatch,
    plans: Sequence[TourPlan],
    energy: np.ndarray,
    spec: JobSpec,
    r: int,
) -> None:
    """Shannon efficiency of every lane; experiment 0's last run also keeps its trajectories."""
    assert batch.trajectories is not None
    worlds = [x.worlds[a] for x, a in slots]
    eff = optimum.shannon_efficiency(batch.trajectories, worlds, energy)
    for i, (x, a) in enumerate(slots):
        x.shannon[a, r] = eff[i]
    if r != spec.n_runs - 1 or exps[0].index != 0:
        return
    keep = [i for i, (x, _) in enumerate(slots) if x.index == 0]
    exps[0].samples = tuple(
        _sample(exps[0], spec.protocol.algorithms[slots[i][1]], batch, plans[i], i) for i in keep
    )


def _sample(x: _Experiment, algorithm: str, batch: TourBatch, plan: TourPlan, i: int) -> SampleTour:
    assert batch.trajectories is not None
    traj = batch.trajectories[i]
    return SampleTour(
        algorithm=algorithm,
        x_m=traj.x_m,
        y_m=traj.y_m,
        power_w=traj.power_w,
        waypoints_m=np.array(plan.waypoints_m),
        assumed_m=np.array(x.problem.assumed_positions_m),
        world=x.problem.world,
    )


def _fly_exploit(exps: list[_Experiment], spec: JobSpec, r: int) -> None:
    """Each agent's learned mean policy after run r's last trial, in its own lanes (one batch).

    σ = 0 and no waypoint draw (``greedy_proposal``): the tour is a function of (world, plan),
    so its generator is a fixed one that no other tour shares, and no learner stream moves.
    """
    worlds, plans, slots = [], [], []
    for x in exps:
        for a, agent in enumerate(x.agents):
            worlds.append(x.worlds[a])
            plans.append(
                lanes.plan_from_proposal(
                    agent.greedy_proposal(), x.order, d_max_m=float(x.d_max_m[r])
                )
            )
            slots.append((x, a))
    batch = fly_tours(worlds, plans, [np.random.Generator(np.random.PCG64(0)) for _ in plans])
    energy = batch.energy_j.sum(axis=1)
    for i, (x, a) in enumerate(slots):
        x.exploit_energy_j[a, r], x.exploit_length_m[a, r] = energy[i], batch.length_m[i]


def _end_runs(exps: list[_Experiment], r: int) -> None:
    for x in exps:
        for a, agent in enumerate(x.agents):
            agent.end_run()
            x.quality[a, r] = agent.quality
            x.theta_meta[a, r] = agent.theta_meta


def run_job(spec: JobSpec, progress: Progress | None = None) -> list[ExperimentRecord]:
    """Fly every run and trial of the job's experiments; one record per experiment."""
    exps = [_Experiment(spec, e) for e in spec.experiments]
    for r in range(spec.n_runs):
        _start_runs(exps, spec, r)
        for t in range(spec.n_trials):
            _fly_trial(exps, spec, r, t)
            if progress is not None:
                progress(len(exps))
        _fly_exploit(exps, spec, r)
        _end_runs(exps, r)
    return [x.record() for x in exps]
