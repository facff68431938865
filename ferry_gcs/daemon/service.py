"""``LearningDaemon``: the ground station that learns between flights (docs/DAEMON.md).

Per trial, in the paper's order: ``propose`` (agent) → ``fly`` (clamp into the geofence, push
node and radio params, upload + verify, start, follow under a watchdog, fetch the report) →
``learn`` (agent.observe) → ``persist`` (append the trial to trials.jsonl with fsync, then the
checkpoint atomically, written by a thread while the next tour flies: never more than the one
trial behind the log that resume re-derives). A refused mission, a lost link, a missing or
aborted report abort the attempt WITHOUT learning; it is flown again (same proposal, same
TOUR_ID, so the SITL draws the same) up to ``max_attempts`` times, then the run fails with the
reason (exit 1). One exception: a report ABORTED with the flown length at or past the mission's
``d_hardmax_m`` is the range limit, not a fault (flown again, the same draw aborts again). That
trial is logged as flown-and-aborted (update with ``aborted`` true, reward None, summary reward
NaN, ``ended_by`` "d_hardmax"), counts toward ``--trials``, and the agent discards the proposal
unlearned (``Agent.discard``) so the next trial is a fresh draw. Resume and replay recognise such
a record by its report's ABORTED flag (faults are never logged) and discard the same way.

Resume: a trial is done once its line is in trials.jsonl. The checkpoint holds the agent state
(rng streams included) after trial k. If the log holds k + 1 trials (a crash between the append
and the rename), the agent re-proposes trial k + 1 — which must equal the logged proposal — and
re-observes the logged report: exactly the state the lost checkpoint held. A crash mid-tour
leaves the checkpoint at k, and the same proposal is flown again under the same TOUR_ID.
"""

from __future__ import annotations

import json
import logging
import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from ferry_gcs.config import MissionSpec
from ferry_gcs.config.problem import problem_info, reference_proposal
from ferry_gcs.daemon.exploit import checkpoint_agent, checkpoint_config, exploit_agent
from ferry_gcs.daemon.flight import (
    FlightResult,
    HeartbeatWatch,
    TourAborted,
    fly_tour,
    step,
    without_nonce,
)
from ferry_gcs.daemon.flight_watch import FlightWatch
from ferry_gcs.daemon.metrics import MetricsWriter
from ferry_gcs.daemon.node_checks import ReportComponents, req_mismatches, req_warning
from ferry_gcs.daemon.plausibility import ImplausibleReport, ReportBounds, check_logged
from ferry_gcs.daemon.records import (
    CHECKPOINT_VERSION,
    Checkpoint,
    PushedParams,
    ReferenceTour,
    TrialRecord,
    TrialSummary,
    proposal_to_dict,
    total_energy_j,
)
from ferry_gcs.daemon.store import METRICS, ResumePoint, RunStore
from ferry_gcs.daemon.tour_setup import (
    REFERENCE_TOUR_ID,
    NodeMap,
    TourSetup,
    map_nodes,
    tour_setup,
)
from ferry_gcs.daemon.vehicle import Vehicle
from ferry_gcs.errors import ConfigError, FerryError, LinkError
from ferry_gcs.learning import Agent, LearnerConfig, ProblemInfo, TrialUpdate, make_agent
from ferry_gcs.learning.exploit import ExploitAgent
from ferry_gcs.learning.records import Rows, RunUpdate, rows
from ferry_gcs.learning.trial import Proposal, TourReport
from ferry_gcs.mavlink.flavour import Flavour
from ferry_gcs.mavlink.messages import FerryTourNode, Message, MissionItemInt
from ferry_gcs.mavlink.nodes import NodeDirectory
from ferry_gcs.mavlink.vehicle import TourProgress

__all__ = ["DaemonSettings", "LearningDaemon", "RunFailed"]

log = logging.getLogger(__name__)


class RunFailed(FerryError):
    """The run cannot go on (a tour failed every attempt, the vehicle never came back)."""


@dataclass(frozen=True, slots=True, kw_only=True)
class DaemonSettings:
    """Run-level settings (the CLI flags)."""

    algorithm: str
    trials: int
    """The run's total number of trials (a resumed run stops at the same total)."""
    seed: int
    """The agent's seed."""
    max_attempts: int = 3
    """Flights of one tour before the run fails."""
    tour_timeout_s: float = 120.0
    """Watchdog on following one tour [s wall]."""
    vehicle_return_s: float = 30.0
    """How long to wait for the vehicle's HEARTBEAT after a link failure [s]."""
    exploit: dict[str, Any] | None = None
    """Exploit mode: the learned mean policy to fly on every trial (``daemon.exploit``)."""


def _normalised(x: Any) -> Any:
    # What the value looks like after a round trip through trials.jsonl.
    return json.loads(json.dumps(x))


def refeed_trial(agent: Agent | ExploitAgent, record: TrialRecord) -> tuple[Any, Any]:
    """Feed one logged trial through ``agent`` as the daemon did: propose, observe its logged
    report, discard a d_hardmax trial. Returns (proposal, update) as trials.jsonl holds them,
    for the caller to compare with ``record.to_dict()`` (resume, extension and replay)."""
    proposal = _normalised(proposal_to_dict(agent.propose()))
    update = agent.observe(record.report)
    if record.report.aborted:
        agent.discard()  # a d_hardmax trial: logged, never learned
    return proposal, _normalised(update.as_dict())


class LearningDaemon:
    """Flies ``settings.trials`` learning tours of ``mission`` on ``vehicle``, persisting each.

    Parameters
    ----------
    mission : MissionSpec
    store : RunStore
        The run folder (created or resumed by ``run``).
    vehicle : Vehicle
        A ``ferry_gcs.mavlink.VehicleClient`` (or the same methods).
    settings : DaemonSettings
    on_trial : callable, optional
        Called with each ``TrialSummary`` once the trial is persisted.
    before_attempt : callable, optional
        Called with (tour_id, attempt) before every flight (tests inject faults here).
    mission_file : str
        How node-map errors name the mission (``FILE: nodes[i].id: ...``).
    """

    def __init__(
        self,
        mission: MissionSpec,
        store: RunStore,
        vehicle: Vehicle,
        settings: DaemonSettings,
        *,
        on_trial: Callable[[TrialSummary], None] | None = None,
        before_attempt: Callable[[int, int], None] | None = None,
        wall_clock: Callable[[], float] = time.time,
        mission_file: str = "mission",
    ) -> None:
        self.mission = mission
        self.mission_file = mission_file
        self.nodes: NodeMap | None = None
        """Mission node -> component and radio index; discovered at session start and again
        after the vehicle came back from a link failure."""
        self.store = store
        self.vehicle = vehicle
        self.settings = settings
        self.on_trial = on_trial
        self.before_attempt = before_attempt
        self.wall_clock = wall_clock
        self.reference: ReferenceTour | None = None
        self.agent: Agent | ExploitAgent | None = None
        self.d_max_m = float("nan")
        self.metrics = MetricsWriter(store.file(METRICS))
        self._watch = HeartbeatWatch(vehicle)
        self._components = ReportComponents(vehicle)
        self._flight_watch = FlightWatch(vehicle)
        self._bounds = ReportBounds(
            n_nodes=len(mission.nodes),
            acceptance_m=mission.acceptance_radius_m,
            straight_m=math.dist(mission.start_m, mission.end_m),
        )
        self._silent_nodes = False
        """No node answered FERRY_NODE_INFO this session: retries keep the positional map
        instead of paying the silent discovery (ack_s x (retries + 1)) again."""
        self._req_warned: tuple[tuple[str, float, float], ...] = ()

    # -- the run ----------------------------------------------------------------------------
    def run(
        self, point: ResumePoint, *, on_mapped: Callable[[NodeMap], None] | None = None
    ) -> list[TrialRecord]:
        """Fly the Reference tour if needed, then trials until the total; return all records.

        ``on_mapped(node map)`` runs once the nodes are mapped, before anything flies (a fresh
        session writes its run folder there, so a mission that does not match leaves none).
        """
        self.nodes = self.discover_nodes()
        if on_mapped is not None:
            on_mapped(self.nodes)
        check_logged(
            self.store.path, point.reference, point.trials, n_nodes=len(self.mission.nodes)
        )
        self.reference = point.reference or self.fly_reference()
        self.d_max_m = float(self.reference.d_max_m)
        trials = list(point.trials)
        self.agent = self._restore(point, trials)
        self.metrics.reset()
        for rec in trials:
            self._dump_metrics(rec)
        try:
            for index in range(len(trials), self.settings.trials):
                trials.append(self.run_trial(index))
            self._end_run(len(trials))
        finally:
            # A failed run still leaves its last checkpoint on disk before we return.
            self.store.flush()
        return trials

    def fly_reference(self) -> ReferenceTour:
        """Fly and record the Reference tour (radio OPPORTUNISTIC=0, nodes at full power)."""
        proposal = reference_proposal(self.mission)
        factor = self.mission.reference_factor

        def d_max_of(rep: TourReport) -> float:
            if self.mission.d_max_m is not None:
                return float(self.mission.d_max_m)
            assert factor is not None  # the mission loader requires one of the two
            return float(factor * rep.length_m)

        def usable(rep: TourReport) -> None:
            # Plausible already; it must also scale the run: energy and d_max > 0, finite.
            if not (math.isfinite(d_max_of(rep)) and d_max_of(rep) > 0):
                raise ImplausibleReport(
                    f"Reference tour: d_max {d_max_of(rep)!r} from "
                    f"length {rep.length_m!r} is not a usable range"
                )
            if not total_energy_j(rep) > 0:
                raise ImplausibleReport(
                    f"Reference tour: total energy {total_energy_j(rep)!r}"
                    " J: nodes at full power spent nothing"
                )

        flight, attempts, setup = self.fly(
            lambda nodes: tour_setup(
                self.mission,
                proposal,
                tour_id=REFERENCE_TOUR_ID,
                d_max_m=self.mission.d_max_m,
                nodes=nodes,
            ),
            accept=usable,
        )
        rep = flight.report
        d_max_m = d_max_of(rep)
        reference = ReferenceTour.from_dict(
            ReferenceTour(
                tour_id=REFERENCE_TOUR_ID,
                length_m=rep.length_m,
                duration_s=rep.duration_s,
                energy_j=total_energy_j(rep),
                d_max_m=float(d_max_m),
                reference_factor=factor,
                attempts=attempts,
                report=rep,
                setup=setup.as_dict(),
                wall_s=(flight.wall_start_s, flight.wall_end_s),
            ).to_dict()
        )
        self.store.write_reference(reference)
        log.info(
            "Reference tour: %.2f m, %.1f J; d_max = %.2f m",
            rep.length_m,
            reference.energy_j,
            d_max_m,
        )
        return reference

    def run_trial(self, index: int) -> TrialRecord:
        """One trial: propose → fly → learn → persist. Returns its trials.jsonl record."""
        assert self.agent is not None
        theta_before = self._learned_waypoints()
        proposal = self.agent.propose()
        flight, attempts, setup = self.fly(
            lambda nodes: tour_setup(
                self.mission, proposal, tour_id=index, d_max_m=self.d_max_m, nodes=nodes
            ),
            accept_hardmax=True,
        )
        for c in setup.clamps:
            log.warning(
                "trial %d: waypoint %d clamped into the geofence: %s -> %s",
                index + 1,
                c.visit + 1,
                c.proposed_m,
                c.clamped_m,
            )
        update = self.agent.observe(flight.report)
        if flight.report.aborted:
            log.warning(
                "trial %d: the autopilot cut the tour short at d_hardmax (%.1f m >= "
                "%.1f m): logged, not learned; the next trial is a fresh draw",
                index + 1,
                flight.report.length_m,
                self.mission.d_hardmax_m,
            )
            self.agent.discard()
        record = self._record(index, proposal, setup, flight, update, attempts, theta_before)
        self.store.append_trial(record)
        # The trial is done (fsync'd line); its checkpoint is written while the next tour flies.
        self._checkpoint(index + 1, ended=False, background=True)
        self._dump_metrics(record)
        if self.on_trial is not None:
            self.on_trial(record.summary)
        return record

    # -- flying with retries ----------------------------------------------------------------
    def discover_nodes(self) -> NodeMap:
        """Map the mission's nodes to the vehicle's node components by id.

        A vehicle that does not report node ids (no FERRY_NODE_INFO answer) gets the
        positional map, with one warning, and is not asked again this session.
        ``NodeMapError`` (exit 2) when the ids do not match one to one; ``LinkError`` on a
        protocol violation. Nodes whose own req_bits differ from the mission's: one
        warning (the radio gets the mission's REQi).
        """
        # Asked once this session and nobody answered: not asked again. A vehicle that answered
        # before is asked again on every retry (it may have been replaced).
        directory = None if self._silent_nodes else self.vehicle.discover_nodes()
        if directory is None:
            if not self._silent_nodes:
                log.warning(
                    "the vehicle's nodes do not report their ids (no FERRY_NODE_INFO):"
                    " mission node j goes to component 25 + j, so the mission must list"
                    " the nodes in the world's order"
                )
            self._silent_nodes = True
            return NodeMap.positional(len(self.mission.nodes))
        nodes = map_nodes(self.mission, directory, where=self.mission_file)
        reqs = req_mismatches(self.mission, directory)
        if reqs and reqs != self._req_warned:
            log.warning("%s", req_warning(reqs))
        self._req_warned = reqs
        if self.nodes is not None and nodes != self.nodes:
            log.warning(
                "the vehicle's node components changed after the reconnect: %s",
                nodes.as_dict(self.mission.node_ids)["nodes"],
            )
        return nodes

    def fly(
        self,
        make_setup: Callable[[NodeMap], TourSetup],
        *,
        accept_hardmax: bool = False,
        accept: Callable[[TourReport], None] | None = None,
    ) -> tuple[FlightResult, int, TourSetup]:
        """Fly ``make_setup(node map)`` until one attempt completes; ``RunFailed`` after
        ``max_attempts``. Returns the flight, its attempt number and the setup it flew.

        After a failed attempt the vehicle may have restarted (or been replaced): the nodes
        are discovered again and the setup rebuilt on the new map before the next attempt.
        With ``accept_hardmax`` a tour aborted at d_hardmax completes the attempt (its
        ``FlightResult`` holds the ABORTED report, ``ended_by`` "d_hardmax"). ``accept(report)``
        may refuse a flown report with a ``LinkError`` (a fault like any other).
        """
        if self.nodes is None:
            self.nodes = self.discover_nodes()
        setup = make_setup(self.nodes)
        reasons: list[str] = []
        for attempt in range(1, self.settings.max_attempts + 1):
            if self.before_attempt is not None:
                self.before_attempt(setup.tour_id, attempt)
            self._watch.reset()
            tap = _Tap(self.vehicle)
            wall_start_s = self.wall_clock()
            try:
                if attempt > 1:
                    # Named as fly_tour names its steps: the reason reads "node discovery: ...".
                    self.nodes = step("node discovery", self.discover_nodes, named_already=True)
                    setup = make_setup(self.nodes)
                flight = fly_tour(
                    tap,
                    setup,
                    tour_timeout_s=self.settings.tour_timeout_s,
                    wall_clock=self.wall_clock,
                    watch=self._watch,
                    components=self._components,
                    flight_watch=self._flight_watch,
                    bounds=self._bounds,
                )
                if accept is not None:
                    accept(flight.report)
                return flight, attempt, setup
            except LinkError as exc:  # TourAborted included
                hardmax = isinstance(exc, TourAborted) and accept_hardmax
                if hardmax and self._hit_hardmax(tap.report, setup.tour_id):
                    return tap.result(setup, wall_start_s, self.wall_clock()), attempt, setup
                reasons.append(str(exc))
                self.store.append_fault(
                    {
                        "tour_id": setup.tour_id,
                        "attempt": attempt,
                        "kind": type(exc).__name__,
                        "reason": str(exc),
                    }
                )
                log.error(
                    "tour %d attempt %d/%d aborted, nothing learned: %s",
                    setup.tour_id,
                    attempt,
                    self.settings.max_attempts,
                    exc,
                )
            if attempt < self.settings.max_attempts:
                self._await_vehicle(setup.tour_id)
        raise RunFailed(
            f"tour {setup.tour_id} failed {self.settings.max_attempts} times; last: {reasons[-1]}"
        )

    def _hit_hardmax(self, report: TourReport | None, tour_id: int) -> bool:
        # The SITL aborts once d > d_hardmax (then flies straight to c): the range limit, not a
        # fault. An ABORTED report short of it (step cap, RTL) is a fault and is retried.
        hard_m = self.mission.d_hardmax_m
        return (
            report is not None
            and report.aborted
            and report.tour_id == tour_id
            and hard_m is not None
            and report.length_m >= hard_m
        )

    def _await_vehicle(self, tour_id: int) -> None:
        try:
            self.vehicle.wait_vehicle(self.settings.vehicle_return_s)
        except LinkError as exc:
            raise RunFailed(f"tour {tour_id}: the vehicle did not come back: {exc}") from exc

    # -- learning state ---------------------------------------------------------------------
    def _problem(self) -> ProblemInfo:
        assert self.reference is not None
        return problem_info(
            self.mission, d_max_m=self.d_max_m, reference_energy_j=float(self.reference.energy_j)
        )

    def _restore(self, point: ResumePoint, trials: Sequence[TrialRecord]) -> Agent | ExploitAgent:
        cp = point.checkpoint
        agent: Agent | ExploitAgent
        if cp is None:
            if self.settings.exploit is not None:
                agent = exploit_agent(self.settings.exploit, self.mission.learner)
            else:
                agent = make_agent(
                    self.settings.algorithm, self.mission.learner, seed=self.settings.seed
                )
            agent.start_run(self._problem())
            done = 0
        else:
            if cp.algorithm != self.settings.algorithm:
                raise ConfigError(
                    f"{self.store.path}: the run uses --algorithm {cp.algorithm},"
                    f" not {self.settings.algorithm}"
                )
            agent = checkpoint_agent(self.store, cp)
            done = int(cp.trials_done)
            if cp.run_ended and self.settings.trials > done:
                # Extending a finished run: the checkpoint holds the agent after its end-of-run
                # update, so the run is rebuilt from the log (the state before that update)
                # and ends again after the last of the new trials.
                if len(trials) != done:
                    raise ConfigError(
                        f"{self.store.path}: trials.jsonl holds {len(trials)} "
                        f"trials but the ended checkpoint {done}"
                    )
                log.info(
                    "%s: extending the run from %d to %d trials",
                    self.store.path,
                    done,
                    self.settings.trials,
                )
                return self._rebuilt(trials, checkpoint_config(self.store, cp))
        if len(trials) not in (done, done + 1):
            raise ConfigError(
                f"{self.store.path}: trials.jsonl holds {len(trials)} trials but "
                f"the checkpoint {done}: the run folder is inconsistent"
            )
        if len(trials) == done + 1:
            self.agent = agent
            self._rederive(trials[-1])
        return agent

    def _rebuilt(self, trials: Sequence[TrialRecord], config: LearnerConfig) -> Agent:
        """A fresh agent fed every logged trial: the state the run had before it ended."""
        self.agent = make_agent(self.settings.algorithm, config, seed=self.settings.seed)
        self.agent.start_run(self._problem())
        for record in trials:
            self._refeed(record)
        return self.agent

    def _refeed(self, record: TrialRecord) -> None:
        assert self.agent is not None
        logged = record.to_dict()
        proposal, update = refeed_trial(self.agent, record)
        if proposal != logged["proposal"]:
            raise ConfigError(
                f"{self.store.path}: trial {record.trial + 1}: the restored agent "
                "proposes another tour than the one logged"
            )
        if update != logged["update"]:
            raise ConfigError(
                f"{self.store.path}: trial {record.trial + 1}: re-observing the "
                "logged report gives another update than the one logged"
            )

    def _rederive(self, record: TrialRecord) -> None:
        """Re-observe the last logged trial whose checkpoint was lost in a crash."""
        self._refeed(record)
        log.info(
            "resume: re-derived the checkpoint of trial %d from trials.jsonl", record.trial + 1
        )
        self._checkpoint(int(record.trial) + 1, ended=False)

    def _dump_metrics(self, rec: TrialRecord) -> None:
        s, u = rec.summary, rec.update
        for key in ("energy_j", "length_m", "energy_ratio", "length_ratio", "reward"):
            self.metrics.record(f"trial/{key}", getattr(s, key))
        self.metrics.record("trial/overrun", float(s.overrun))
        self.metrics.record("trial/attempts", s.attempts)
        self.metrics.record("learner/epoch_step", float(u.epoch_step))
        for j, (p, rt) in enumerate(u.theta_power_after):
            self.metrics.record(f"learner/p_target_{j}", p)
            self.metrics.record(f"learner/rt_db_{j}", rt)
        self.metrics.record("meta/quality", u.quality)
        self.metrics.record("meta/steering", float(u.steering))
        self.metrics.dump(step=int(rec.trial))

    def _end_run(self, n_trials: int) -> None:
        assert self.agent is not None
        cp = self.store.checkpoint()
        if cp is not None and cp.run_ended:
            return
        self._checkpoint(n_trials, ended=True, run_update=self.agent.end_run())

    def _checkpoint(
        self,
        trials_done: int,
        *,
        ended: bool,
        run_update: RunUpdate | None = None,
        background: bool = False,
    ) -> None:
        assert self.agent is not None
        self.store.write_checkpoint(
            Checkpoint(
                version=CHECKPOINT_VERSION,
                algorithm=self.settings.algorithm,
                trials_done=trials_done,
                run_ended=ended,
                d_max_m=self.d_max_m,
                agent=self.agent.state(),
                run_update=run_update,
            ),
            background=background,
        )

    def _learned_waypoints(self) -> Rows:
        assert self.agent is not None
        return rows(self.agent.theta_waypoints_m)

    def _record(
        self,
        index: int,
        proposal: Proposal,
        setup: TourSetup,
        flight: FlightResult,
        update: TrialUpdate,
        attempts: int,
        theta_before: Rows,
    ) -> TrialRecord:
        assert self.reference is not None and self.agent is not None
        rep: TourReport = flight.report
        energy_j = total_energy_j(rep)
        summary = TrialSummary(
            trial=index,
            energy_j=energy_j,
            length_m=rep.length_m,
            energy_ratio=energy_j / self.reference.energy_j,
            length_ratio=rep.length_m / self.reference.length_m,
            overrun=rep.length_m > self.d_max_m,
            attempts=attempts,
            reward=math.nan if update.reward is None else float(update.reward),
        )
        return TrialRecord.logged(
            trial=index,
            tour_id=setup.tour_id,
            attempts=attempts,
            theta_waypoints_before_m=theta_before,
            proposal=proposal,
            setup=setup.as_dict(),
            pushed=PushedParams(
                nodes={str(k): v for k, v in flight.pushed_node_params.items()},
                radio=flight.pushed_radio_params,
            ),
            report=rep,
            update=update,
            theta_waypoints_after_m=self._learned_waypoints(),
            theta_meta=rows(self.agent.theta_meta),
            quality=self.agent.quality,
            summary=summary,
            wall_s=(flight.wall_start_s, flight.wall_end_s),
            ended_by=flight.ended_by,
        )


class _Tap:
    """The vehicle, keeping what one attempt pushed and the report it fetched.

    ``fly_tour`` raises ``TourAborted`` without its report; a d_hardmax abort is still a flown
    trial whose record needs the report and the echoed params.
    """

    def __init__(self, vehicle: Vehicle) -> None:
        self._vehicle = vehicle
        self.report: TourReport | None = None
        self.nodes: dict[int, dict[str, float]] = {}
        self.radio: dict[str, float] = {}

    @property
    def flavour(self) -> Flavour:
        return self._vehicle.flavour

    def wait_vehicle(self, timeout_s: float) -> object:
        return self._vehicle.wait_vehicle(timeout_s)

    def discover_nodes(self) -> NodeDirectory | None:
        return self._vehicle.discover_nodes()

    def take_off(self, altitude_m: float, timeout_s: float) -> bool:
        return self._vehicle.take_off(altitude_m, timeout_s)

    def hold(self) -> None:
        self._vehicle.hold()

    def push_node_params(self, component: int, values: Mapping[str, float]) -> dict[str, float]:
        self.nodes[component] = self._vehicle.push_node_params(component, values)
        return self.nodes[component]

    def push_radio_params(self, values: Mapping[str, float]) -> dict[str, float]:
        self.radio = self._vehicle.push_radio_params(values)
        return self.radio

    def upload_mission(self, items: Sequence[MissionItemInt]) -> object:
        return self._vehicle.upload_mission(items)

    def start_tour(self) -> str:
        return self._vehicle.start_tour()

    def follow_tour(
        self,
        timeout_s: float,
        on_event: Callable[[Message], None] | None = None,
        *,
        tour_id: int | None = None,
        nonce: int | None = None,
    ) -> TourProgress:
        return self._vehicle.follow_tour(timeout_s, on_event, tour_id=tour_id, nonce=nonce)

    def fetch_report(self, tour_id: int, *, nonce: int | None = None) -> TourReport:
        self.report = self._vehicle.fetch_report(tour_id, nonce=nonce)
        return self.report

    def on_heartbeat(self, callback: Callable[[], None]) -> bool:
        return self._vehicle.on_heartbeat(callback)

    def on_report_node(self, callback: Callable[[FerryTourNode], None]) -> bool:
        return self._vehicle.on_report_node(callback)

    def on_autopilot(self, callback: Callable[[Message], None]) -> bool:
        return self._vehicle.on_autopilot(callback)

    def drain(self) -> None:
        self._vehicle.drain()

    def result(self, setup: TourSetup, wall_start_s: float, wall_end_s: float) -> FlightResult:
        """The aborted flight as a ``FlightResult`` (wall times around the whole attempt)."""
        assert self.report is not None
        return FlightResult(
            report=setup.nodes.in_mission_order(self.report),
            pushed_node_params=dict(self.nodes),
            pushed_radio_params=without_nonce(self.radio),
            wall_start_s=wall_start_s,
            wall_end_s=wall_end_s,
            ended_by="d_hardmax",
        )
