"""The run folder's records, typed, with their JSON forms both ways, exactly.

``TrialRecord`` (a line of trials.jsonl), ``ReferenceTour`` (reference.json) and ``Checkpoint``
(checkpoint.json) are what a run leaves on disk and what resume, replay, plots and exports read;
``proposal_*``/``report_*`` are the JSON forms of what a trial exchanges with the vehicle. Every
``to_dict`` writes the keys in the order run folders have always held, so a folder written
before these types existed resumes and replays byte for byte.

Python's ``json`` writes a float with ``repr`` and reads it back bit for bit, and writes
``-Infinity`` for Half-power's R_T = −inf, so a logged record re-enters the learner unchanged.
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass
from typing import Any

from ferry_gcs.learning.config import LearnerConfig, saved_config
from ferry_gcs.learning.records import Rows, RunUpdate, TrialUpdate
from ferry_gcs.learning.trial import NodeReport, PowerParams, Proposal, TourReport

__all__ = [
    "CHECKPOINT_VERSION",
    "Checkpoint",
    "PushedParams",
    "ReferenceTour",
    "TrialRecord",
    "TrialSummary",
    "proposal_from_dict",
    "proposal_to_dict",
    "report_from_dict",
    "report_to_dict",
    "total_energy_j",
]

CHECKPOINT_VERSION = 1


def proposal_to_dict(p: Proposal) -> dict[str, Any]:
    """A ``Proposal`` as plain JSON types."""
    return {
        "waypoints_m": [[float(x), float(y)] for x, y in p.waypoints_m],
        "power": [
            {
                "p_target_frac": float(q.p_target_frac),
                "rt_db": float(q.rt_db),
                "sigma_frac": float(q.sigma_frac),
                "phi_per_db": float(q.phi_per_db),
            }
            for q in p.power
        ],
        "learning_autopilot": bool(p.learning_autopilot),
    }


def proposal_from_dict(d: dict[str, Any]) -> Proposal:
    """Inverse of ``proposal_to_dict``."""
    return Proposal(
        waypoints_m=tuple((float(x), float(y)) for x, y in d["waypoints_m"]),
        power=tuple(PowerParams(**q) for q in d["power"]),
        learning_autopilot=bool(d["learning_autopilot"]),
    )


def report_to_dict(r: TourReport) -> dict[str, Any]:
    """A ``TourReport`` as plain JSON types (nodes in mission order)."""
    return {
        "tour_id": int(r.tour_id),
        "length_m": float(r.length_m),
        "duration_s": float(r.duration_s),
        "failsafe": bool(r.failsafe),
        "aborted": bool(r.aborted),
        "nodes": [
            {
                "energy_j": float(n.energy_j),
                "delivered_bits": float(n.delivered_bits),
                "req_bits": float(n.req_bits),
                "eligibility": [float(e) for e in n.eligibility],
            }
            for n in r.nodes
        ],
    }


def report_from_dict(d: dict[str, Any]) -> TourReport:
    """Inverse of ``report_to_dict``."""
    return TourReport(
        tour_id=int(d["tour_id"]),
        length_m=float(d["length_m"]),
        duration_s=float(d["duration_s"]),
        failsafe=bool(d["failsafe"]),
        aborted=bool(d["aborted"]),
        nodes=tuple(
            NodeReport(
                energy_j=float(n["energy_j"]),
                delivered_bits=float(n["delivered_bits"]),
                req_bits=float(n["req_bits"]),
                eligibility=(float(n["eligibility"][0]), float(n["eligibility"][1])),
            )
            for n in d["nodes"]
        ),
    )


def total_energy_j(report: TourReport) -> float:
    """Σ_j E_j of a tour [J] (unweighted; the reward applies φ_j)."""
    return float(sum(n.energy_j for n in report.nodes))


def _json(x: dict[str, Any]) -> dict[str, Any]:
    """``x`` as it reads back from a JSON file (tuples become lists, numpy floats floats)."""
    back: dict[str, Any] = json.loads(json.dumps(x))
    return back


def _rows(x: Any) -> Rows:
    return tuple(tuple(row) for row in x)


@dataclass(frozen=True, slots=True, kw_only=True)
class TrialSummary:
    """One line of the per-tour output (the ``summary`` of a trials.jsonl record)."""

    trial: int
    energy_j: float
    length_m: float
    energy_ratio: float
    """Σ E_j / the Reference tour's Σ E_j."""
    length_ratio: float
    """d / the Reference tour's d."""
    overrun: bool
    """d > d_max."""
    reward: float
    attempts: int

    def as_dict(self) -> dict[str, Any]:
        """Plain dict (the ``summary`` of a trials.jsonl record)."""
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> TrialSummary:
        """Inverse of ``as_dict``."""
        return cls(**d)


@dataclass(frozen=True, slots=True, kw_only=True)
class PushedParams:
    """The params one flight pushed, as the components echoed them (REAL32)."""

    nodes: dict[str, dict[str, float]]
    """Node component id (as a string, the JSON key) → its params."""
    radio: dict[str, float]

    def to_dict(self) -> dict[str, Any]:
        """JSON form (``pushed`` of a trials.jsonl record)."""
        return {"nodes": {k: dict(v) for k, v in self.nodes.items()}, "radio": dict(self.radio)}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> PushedParams:
        """Inverse of ``to_dict``."""
        return cls(nodes={str(k): dict(v) for k, v in d["nodes"].items()}, radio=dict(d["radio"]))


@dataclass(frozen=True, slots=True, kw_only=True)
class TrialRecord:
    """One line of trials.jsonl: a completed trial, as logged and as resume and replay read it.

    ``to_dict`` gives the logged JSON object (same keys, same order, same values as every run
    folder written before this type existed); ``from_dict`` reads it back without coercing a
    value, so ``from_dict(d).to_dict() == d`` for every logged line.
    """

    trial: int
    """0-based trial index (also the tour's TOUR_ID)."""
    tour_id: int
    attempts: int
    """Flights it took (1 = no retry)."""
    theta_waypoints_before_m: Rows
    """Learned θ_w before the trial, tour order [m]."""
    proposal: Proposal
    setup: dict[str, Any]
    """What was pushed, in ``TourSetup.as_dict`` form (waypoints, clamps, items, params, nodes)."""
    pushed: PushedParams
    report: TourReport
    """Nodes in mission order."""
    update: TrialUpdate
    theta_waypoints_after_m: Rows
    theta_meta: Rows | None
    """Θ after the trial (``meta.theta_meta``)."""
    quality: float | None
    """Smoothed quality q after the trial (``meta.quality``)."""
    summary: TrialSummary
    wall_s: tuple[float, float]
    """Unix time [s] around the flight (selects its fixes in traffic.tlog)."""
    ended_by: str
    """How the flight ended ("complete", or "d_hardmax" for a range-limit abort)."""

    def to_dict(self) -> dict[str, Any]:
        """The trials.jsonl object (JSON types only)."""
        return _json(
            {
                "trial": self.trial,
                "tour_id": self.tour_id,
                "attempts": self.attempts,
                "theta_waypoints_before_m": self.theta_waypoints_before_m,
                "proposal": proposal_to_dict(self.proposal),
                "setup": self.setup,
                "pushed": self.pushed.to_dict(),
                "report": report_to_dict(self.report),
                "update": self.update.as_dict(),
                "theta_waypoints_after_m": self.theta_waypoints_after_m,
                "meta": {"theta_meta": self.theta_meta, "quality": self.quality},
                "summary": self.summary.as_dict(),
                "wall_s": self.wall_s,
                "ended_by": self.ended_by,
            }
        )

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> TrialRecord:
        """Inverse of ``to_dict``; ``KeyError``/``TypeError``/``ValueError`` on a bad record."""
        meta = d["meta"]
        theta_meta = meta["theta_meta"]
        start, end = d["wall_s"]
        return cls(
            trial=d["trial"],
            tour_id=d["tour_id"],
            attempts=d["attempts"],
            theta_waypoints_before_m=_rows(d["theta_waypoints_before_m"]),
            proposal=proposal_from_dict(d["proposal"]),
            setup=d["setup"],
            pushed=PushedParams.from_dict(d["pushed"]),
            report=report_from_dict(d["report"]),
            update=TrialUpdate.from_dict(d["update"]),
            theta_waypoints_after_m=_rows(d["theta_waypoints_after_m"]),
            theta_meta=None if theta_meta is None else _rows(theta_meta),
            quality=meta["quality"],
            summary=TrialSummary.from_dict(d["summary"]),
            wall_s=(start, end),
            ended_by=d["ended_by"],
        )

    @classmethod
    def logged(cls, **fields: Any) -> TrialRecord:
        """The record exactly as it reads back from trials.jsonl (so a fresh run and a resumed
        one hold equal records): ``from_dict(to_dict(...))``."""
        return cls.from_dict(cls(**fields).to_dict())


@dataclass(frozen=True, slots=True, kw_only=True)
class ReferenceTour:
    """reference.json: the Reference tour flown before the first trial (not a trial)."""

    tour_id: int
    length_m: float
    duration_s: float
    energy_j: float
    """Σ_j E_j of the tour [J]."""
    d_max_m: float
    """The run's d_max: the mission's, or reference_factor × length_m."""
    reference_factor: float | None
    attempts: int
    report: TourReport
    setup: dict[str, Any]
    """``TourSetup.as_dict`` of what was pushed."""
    wall_s: tuple[float, float]

    @property
    def waypoints_m(self) -> list[list[float]]:
        """The flown waypoints (after any geofence clamp), tour order [m]."""
        return [list(w) for w in self.setup["waypoints_m"]]

    def to_dict(self) -> dict[str, Any]:
        """reference.json's object (JSON types only)."""
        return _json(
            {
                "tour_id": self.tour_id,
                "length_m": self.length_m,
                "duration_s": self.duration_s,
                "energy_j": self.energy_j,
                "d_max_m": self.d_max_m,
                "reference_factor": self.reference_factor,
                "attempts": self.attempts,
                "report": report_to_dict(self.report),
                "setup": self.setup,
                "wall_s": self.wall_s,
            }
        )

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> ReferenceTour:
        """Inverse of ``to_dict``."""
        start, end = d["wall_s"]
        return cls(
            tour_id=d["tour_id"],
            length_m=d["length_m"],
            duration_s=d["duration_s"],
            energy_j=d["energy_j"],
            d_max_m=d["d_max_m"],
            reference_factor=d["reference_factor"],
            attempts=d["attempts"],
            report=report_from_dict(d["report"]),
            setup=d["setup"],
            wall_s=(start, end),
        )


@dataclass(frozen=True, slots=True, kw_only=True)
class Checkpoint:
    """checkpoint.json: the agent after ``trials_done`` trials (the run state resume restores)."""

    version: int
    algorithm: str
    trials_done: int
    run_ended: bool
    """``Agent.end_run`` was applied (the run cannot be extended)."""
    d_max_m: float
    agent: dict[str, Any]
    """``Agent.state()`` (rng streams included)."""
    run_update: RunUpdate | None
    """What ``end_run`` did, once the run ended."""

    def learner_config(self) -> LearnerConfig:
        """The learner settings the run flew with (fields an older state lacks: what they did).

        ``ValueError`` when the state names a setting this version does not know.
        """
        return saved_config(self.agent["config"])

    def to_dict(self) -> dict[str, Any]:
        """checkpoint.json's object."""
        return {
            "version": self.version,
            "algorithm": self.algorithm,
            "trials_done": self.trials_done,
            "run_ended": self.run_ended,
            "d_max_m": self.d_max_m,
            "agent": self.agent,
            "run_update": None if self.run_update is None else self.run_update.as_dict(),
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Checkpoint:
        """Inverse of ``to_dict``; ``ValueError`` for another version, ``KeyError`` for a
        missing field."""
        if d.get("version") != CHECKPOINT_VERSION:
            raise ValueError(f"checkpoint version {d.get('version')!r}")
        run_update = d["run_update"]
        return cls(
            version=d["version"],
            algorithm=d["algorithm"],
            trials_done=d["trials_done"],
            run_ended=d["run_ended"],
            d_max_m=d["d_max_m"],
            agent=d["agent"],
            run_update=None if run_update is None else RunUpdate.from_dict(run_update),
        )
