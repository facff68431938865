"""Is a tour report one the aircraft could have produced? The ONE check before anything is learned.

The vehicle is an untrusted peer: its report is checked against itself and against what the
ground station watched of the flight, and a report that fails is never learned from, never
written to trials.jsonl or reference.json, and its attempt is retried like any other fault
(``ImplausibleReport`` is a ``LinkError``). Pure: ``report_problems(report, bounds, observed)``
looks at nothing else.

Checks, in this order (the first failing one is the reason given):

1. every number finite: length, duration, each node's energy, delivered and required bits and
   both eligibilities (NaN, ±inf never reach the learner, θ or the disk);
2. no negative energy, bits or length; a positive duration;
3. the node set is the mission's: one record per mission node (``n_nodes``);
4. length ≥ the straight distance a → c less the end's acceptance radius (the tour ends within
   it of c) less ``LENGTH_TOL_M`` (not for an ABORTED report: those are faults, or cut at
   d_hardmax, past which the aircraft flew on to c);
5. with an observation of the flight (``FlightObservation``: the autopilot's own
   GLOBAL_POSITION_INT ``time_boot_ms`` and ground speed, as the GCS received them around the
   events that started and ended the tour): the duration within the watched window's bounds
   ± ``duration_tol_s``, and the length at most the fastest watched ground speed × the longest
   the window allows, both with the tolerances below.

Tolerances (stated, and in docs/DAEMON.md): time ``DURATION_TOL_S`` + ``DURATION_TOL_FRAC`` of
the window (the report's clock vs GLOBAL_POSITION_INT's, a step of rounding); speed
``SPEED_TOL_FRAC`` (wind, a turn's outer wing; the observed speed is sampled).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from ferry_gcs.daemon.records import ReferenceTour, TrialRecord
from ferry_gcs.errors import ConfigError, LinkError
from ferry_gcs.learning.trial import TourReport

__all__ = [
    "DURATION_TOL_FRAC",
    "DURATION_TOL_S",
    "LENGTH_TOL_M",
    "SPEED_TOL_FRAC",
    "FlightObservation",
    "ImplausibleReport",
    "ReportBounds",
    "check_logged",
    "check_node_count",
    "check_report",
    "report_problems",
    "value_problems",
]

DURATION_TOL_S = 1.0
"""Absolute slack on the duration bounds [s]."""
DURATION_TOL_FRAC = 0.05
"""Relative slack on the duration bounds (of the watched window's upper bound)."""
SPEED_TOL_FRAC = 0.10
"""Relative slack on the fastest watched ground speed."""
LENGTH_TOL_M = 0.01
"""Slack on the straight-distance floor [m] (degE7 rounding of a and c)."""


class ImplausibleReport(LinkError):
    """The report is not one the aircraft could have flown: not learned, the attempt retried."""

    def __init__(self, message: str, *, step: str = "tour report") -> None:
        super().__init__(message, step=step)


@dataclass(frozen=True, slots=True, kw_only=True)
class ReportBounds:
    """What the mission says any report of it must satisfy."""

    n_nodes: int
    straight_m: float
    """|c − a| [m]."""
    acceptance_m: float
    """The tour ends within this distance of c [m]."""


@dataclass(frozen=True, slots=True, kw_only=True)
class FlightObservation:
    """What the GCS itself watched of one flight, in the autopilot's clock (time_boot_ms).

    ``min_s``/``max_s``: the shortest and longest the tour can have lasted given the fixes
    received just before and just after its start and end events; None when the GCS saw no
    fix on that side. ``max_speed_mps``: the fastest ground speed the fixes showed in the
    window (their vx/vy, or the distance between two fixes over their time step).
    """

    min_s: float | None
    max_s: float | None
    max_speed_mps: float | None
    fixes: int
    """GLOBAL_POSITION_INT fixes inside the window."""


def _finite(x: float) -> bool:
    return isinstance(x, int | float) and math.isfinite(x)


def value_problems(report: TourReport, *, n_nodes: int | None = None) -> list[str]:
    """Checks 1–3: finite, signed right, one record per node (a logged record gets these too)."""
    out: list[str] = []
    for name, value in (("length_m", report.length_m), ("duration_s", report.duration_s)):
        if not _finite(value):
            out.append(f"{name} {value!r} is not a finite number")
    for j, node in enumerate(report.nodes):
        fields = (
            ("energy_j", node.energy_j),
            ("delivered_bits", node.delivered_bits),
            ("req_bits", node.req_bits),
            ("eligibility[0]", node.eligibility[0]),
            ("eligibility[1]", node.eligibility[1]),
        )
        for name, value in fields:
            if not _finite(value):
                out.append(f"node {j} {name} {value!r} is not a finite number")
            elif value < 0 and not name.startswith("eligibility"):
                out.append(f"node {j} {name} {value!r} is negative")
        if len(node.eligibility) != 2:
            out.append(f"node {j} has {len(node.eligibility)} eligibilities, not 2")
    if _finite(report.length_m) and report.length_m < 0:
        out.append(f"length_m {report.length_m!r} is negative")
    if _finite(report.duration_s) and report.duration_s <= 0:
        out.append(f"duration_s {report.duration_s!r} is not positive")
    if n_nodes is not None and len(report.nodes) != n_nodes:
        out.append(_count_problem(report, n_nodes))
    return out


def _count_problem(report: TourReport, n_nodes: int) -> str:
    return f"{len(report.nodes)} node records, the mission has {n_nodes} nodes"


def check_node_count(report: TourReport, n_nodes: int) -> None:
    """``ImplausibleReport`` unless the report holds one record per mission node (check 3,
    made before the records are put in mission order)."""
    if len(report.nodes) != n_nodes:
        raise ImplausibleReport(
            f"tour {report.tour_id}: implausible report: {_count_problem(report, n_nodes)}"
        )


def report_problems(
    report: TourReport, bounds: ReportBounds, observed: FlightObservation | None = None
) -> list[str]:
    """Every reason the report is implausible (empty: plausible)."""
    out = value_problems(report, n_nodes=bounds.n_nodes)
    if out:
        return out  # the bounds below compare numbers that are not numbers
    floor_m = bounds.straight_m - bounds.acceptance_m - LENGTH_TOL_M
    # An ABORTED tour (RTL, step cap) may stop short of c; one cut at d_hardmax still flew on
    # to c, and is the only aborted report ever recorded (a short one is a fault anyway).
    if report.length_m < floor_m and not report.aborted:
        out.append(
            f"length_m {report.length_m:.3f} is shorter than the straight distance "
            f"a -> c ({bounds.straight_m:.3f} m, less {bounds.acceptance_m:g} m "
            "acceptance)"
        )
    if observed is None:
        return out
    if observed.fixes and observed.max_s is None:
        out.append(
            "the GCS received no position fix after the tour's end: the report's "
            "duration and length cannot be checked"
        )
    longest_s = observed.max_s
    tol_s = DURATION_TOL_S + DURATION_TOL_FRAC * (
        longest_s if longest_s is not None else (observed.min_s or 0.0)
    )
    if observed.min_s is not None and report.duration_s < observed.min_s - tol_s:
        out.append(
            f"duration_s {report.duration_s:.3f} is shorter than the flight the GCS "
            f"watched (at least {observed.min_s:.3f} s by the autopilot's clock, "
            f"tolerance {tol_s:.2f} s)"
        )
    if longest_s is not None and report.duration_s > longest_s + tol_s:
        out.append(
            f"duration_s {report.duration_s:.3f} is longer than the flight the GCS "
            f"watched (at most {longest_s:.3f} s by the autopilot's clock, tolerance "
            f"{tol_s:.2f} s)"
        )
    if longest_s is not None and observed.max_speed_mps is not None:
        reach_m = (
            observed.max_speed_mps * (1.0 + SPEED_TOL_FRAC) * (longest_s + tol_s)
            + bounds.acceptance_m
        )
        if report.length_m > reach_m:
            out.append(
                f"length_m {report.length_m:.3f} is farther than the aircraft can fly "
                f"in the watched flight ({observed.max_speed_mps:.3f} m/s at most for "
                f"{longest_s:.3f} s: {reach_m:.3f} m with tolerances)"
            )
    return out


def check_report(
    report: TourReport, bounds: ReportBounds, observed: FlightObservation | None = None
) -> None:
    """``ImplausibleReport`` naming the first problem (and how many more) of ``report``."""
    problems = report_problems(report, bounds, observed)
    if problems:
        more = f" (+{len(problems) - 1} more)" if len(problems) > 1 else ""
        raise ImplausibleReport(f"tour {report.tour_id}: implausible report: {problems[0]}{more}")


def check_logged(
    run_dir: Path, reference: ReferenceTour | None, trials: Sequence[TrialRecord], *, n_nodes: int
) -> None:
    """``ConfigError`` (one line naming the file and trial) for a logged record that could
    never have passed ``check_report`` (written by an older ferry that learned anything).

    Resume and replay call it before a logged number reaches the learner.
    """
    if reference is not None:
        where = f"{Path(run_dir) / 'reference.json'}: Reference tour"
        for key in ("d_max_m", "energy_j", "length_m"):
            value = getattr(reference, key)
            if not (_finite(value) and value > 0):
                raise ConfigError(
                    f"{where}: {key} {value!r} is not a positive finite number "
                    "(recorded by an older version?); this run folder cannot be "
                    "resumed or replayed"
                )
        _check_logged_report(where, reference.report, n_nodes)
    for rec in trials:
        _check_logged_report(
            f"{Path(run_dir) / 'trials.jsonl'}: trial {rec.trial!r}", rec.report, n_nodes
        )


def _check_logged_report(where: str, report: TourReport, n_nodes: int) -> None:
    problems = value_problems(report, n_nodes=n_nodes)
    if problems:
        raise ConfigError(
            f"{where}: report: {problems[0]} (recorded by an older version?); "
            "this run folder cannot be resumed or replayed"
        )
