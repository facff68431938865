"""Flying one tour over MAVLink: push params, upload + verify, start, follow, fetch the report.

``fly_tour(vehicle, setup)`` is the one call the daemon makes per attempt. ``vehicle`` is a
``Vehicle``: ``ferry_gcs.mavlink.VehicleClient``, ``SplitVehicle`` (two links) or a test's
scripted one. Every failure is a ``LinkError`` whose ``step`` (and message) says which step
failed; the daemon then aborts the attempt without learning and retries it.
"""

from __future__ import annotations

import logging
import secrets
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import TypeVar

from ferry_gcs.daemon.flight_watch import FlightWatch
from ferry_gcs.daemon.node_checks import ReportComponents
from ferry_gcs.daemon.plausibility import ReportBounds, check_node_count, check_report
from ferry_gcs.daemon.tour_setup import TourSetup
from ferry_gcs.daemon.vehicle import Vehicle
from ferry_gcs.errors import LinkError
from ferry_gcs.learning.trial import TourReport
from ferry_gcs.mavlink.flavour import first_tour_seq

__all__ = [
    "NONCE_PARAMS",
    "FlightResult",
    "HeartbeatWatch",
    "TourAborted",
    "Vehicle",
    "fly_tour",
    "new_nonce",
    "with_nonce",
    "without_nonce",
]

log = logging.getLogger(__name__)
T = TypeVar("T")


class TourAborted(LinkError):
    """The vehicle flew the tour but marked it aborted (d_hardmax, RTL): not learned from."""


@dataclass(frozen=True, slots=True, kw_only=True)
class FlightResult:
    """One completed flight."""

    report: TourReport
    """The tour report, nodes in mission order (read through ``setup.nodes``)."""
    pushed_node_params: dict[int, dict[str, float]]
    """Component → params as the nodes echoed them (REAL32)."""
    pushed_radio_params: dict[str, float]
    wall_start_s: float
    wall_end_s: float
    """Unix time [s] around the flight (selects its fixes in traffic.tlog)."""
    ended_by: str


def step(what: str, fn: Callable[[], T], *, named_already: bool = False) -> T:
    """``fn()``, its ``LinkError``/``ValueError`` re-raised as a ``LinkError`` whose ``step`` is
    ``what`` and whose message starts "what: " (the operator reads "mission upload: ..." and
    not a bare timeout). ``named_already``: an error that already names ``what`` as its step
    passes unchanged; so does one whose message already starts "what:" (no "mission upload:
    mission upload: ..." stutter)."""
    try:
        return fn()
    except LinkError as exc:
        if (named_already and exc.step == what) or str(exc).startswith(f"{what}:"):
            raise
        raise LinkError(f"{what}: {exc}", step=what) from exc
    except ValueError as exc:
        raise LinkError(f"{what}: {exc}", step=what) from exc


def _push_node(vehicle: Vehicle, component: int, values: dict[str, float]) -> dict[str, float]:
    return step(f"node {component} params", lambda: vehicle.push_node_params(component, values))


class HeartbeatWatch:
    """The longest gap between the autopilot's HEARTBEATs since ``reset`` [s].

    A vehicle that restarts between the param push and the flight would fly the tour with its
    default params; a gap longer than the heartbeat-loss limit anywhere in the attempt
    therefore aborts it, whichever step was running.
    """

    def __init__(self, vehicle: Vehicle, clock: Callable[[], float] = time.monotonic) -> None:
        self._clock = clock
        self._last_s = clock()
        self.max_gap_s = 0.0
        self.attached = vehicle.on_heartbeat(self._on_heartbeat)

    def _on_heartbeat(self) -> None:
        now_s = self._clock()
        self.max_gap_s = max(self.max_gap_s, now_s - self._last_s)
        self._last_s = now_s

    def reset(self) -> None:
        """Start a new attempt."""
        self._last_s = self._clock()
        self.max_gap_s = 0.0

    def gap_s(self) -> float:
        """The longest gap so far, counting the one still open (0 for a vehicle without a link)."""
        if not self.attached:
            return 0.0
        return max(self.max_gap_s, self._clock() - self._last_s)


NONCE_PARAMS = ("NONCE_HI", "NONCE_LO")
"""The ferry radio's nonce params: 24 bits each (exact in REAL32), 48 bits in all."""


def new_nonce() -> int:
    """A fresh unguessable 48-bit nonce (``secrets``: the seeded streams are not touched), > 0."""
    return secrets.randbelow((1 << 48) - 1) + 1


def with_nonce(radio_params: dict[str, float], nonce: int) -> dict[str, float]:
    """The radio params with NONCE_HI/NONCE_LO added before TOUR_ID (which stays last)."""
    out = {k: v for k, v in radio_params.items() if k != "TOUR_ID"}
    out["NONCE_HI"] = float(nonce >> 24)
    out["NONCE_LO"] = float(nonce & 0xFFFFFF)
    if "TOUR_ID" in radio_params:
        out["TOUR_ID"] = radio_params["TOUR_ID"]
    return out


def without_nonce(radio_params: dict[str, float]) -> dict[str, float]:
    """The radio params as the trial record keeps them: the nonce is the attempt's, not the
    tour's (a retried or resumed tour gets another, and the record stays the same)."""
    return {k: v for k, v in radio_params.items() if k not in NONCE_PARAMS}


def _tour_seqs(vehicle: Vehicle, setup: TourSetup) -> tuple[int, int]:
    # The tour's first (a) and last (c) item in the vehicle's seqs: the setup's items keep
    # home at 0 (ArduPilot's layout); a PX4 vehicle holds them without it, one seq lower.
    first = first_tour_seq(vehicle.flavour)
    return first, first + len(setup.items) - 2


def fly_tour(
    vehicle: Vehicle,
    setup: TourSetup,
    *,
    tour_timeout_s: float,
    wall_clock: Callable[[], float] = time.time,
    watch: HeartbeatWatch | None = None,
    heartbeat_loss_s: float = 3.0,
    components: ReportComponents | None = None,
    flight_watch: FlightWatch | None = None,
    bounds: ReportBounds | None = None,
) -> FlightResult:
    """Take off if on the ground, hold, push, upload (verified), start, follow, collect.

    ``components`` (attached to the report's link) checks each FERRY_TOUR_NODE's
    ``node_component`` against ``setup.nodes``; a mismatch is a ``LinkError``.
    ``flight_watch`` (attached to the autopilot's link) must have seen the tour flown, and
    the report must pass ``plausibility.check_report`` against ``bounds`` and what the watch
    saw (``ImplausibleReport``, a ``LinkError``): nothing implausible is ever learned. Each
    attempt pushes a fresh nonce (NONCE_HI/NONCE_LO) and takes only a report carrying it.

    Raises
    ------
    LinkError
        Any step failed (refused param or mission, lost heartbeat, watchdog, missing report).
    TourAborted
        The report came back with the ABORTED flag.
    """
    # A tour starts airborne: from the ground, NAV_TAKEOFF to the tour altitude first. It is
    # not part of the tour (the field counts from the start point a on).
    altitude_m = setup.items[1].z
    if step("takeoff", lambda: vehicle.take_off(altitude_m, tour_timeout_s)):
        log.info("tour %d: took off to %.0f m", setup.tour_id, altitude_m)
    # Park the aircraft (LOITER) before anything of the next tour changes on board.
    step("hold", vehicle.hold)
    nodes = {comp: _push_node(vehicle, comp, values) for comp, values in setup.node_params.items()}
    nonce = new_nonce()
    radio = without_nonce(
        step(
            "radio params", lambda: vehicle.push_radio_params(with_nonce(setup.radio_params, nonce))
        )
    )
    step("mission upload", lambda: vehicle.upload_mission(setup.items))
    wall_start_s = wall_clock()
    if components is not None:
        # This tour's records come from now on (a retry re-flies the same TOUR_ID).
        components.reset()
    if flight_watch is not None:
        flight_watch.start(*_tour_seqs(vehicle, setup))
    how = step("start", vehicle.start_tour)
    log.debug("tour %d started (%s)", setup.tour_id, how)
    progress = step(
        "follow", lambda: vehicle.follow_tour(tour_timeout_s, tour_id=setup.tour_id, nonce=nonce)
    )
    wall_end_s = wall_clock()
    report = step("tour report", lambda: vehicle.fetch_report(setup.tour_id, nonce=nonce))
    if flight_watch is not None:
        flight_watch.await_end_fix()
    # A record sent right behind the ones the report was assembled from is checked too.
    vehicle.drain()
    if watch is not None and watch.gap_s() > heartbeat_loss_s:
        raise LinkError(
            f"tour {setup.tour_id}: the autopilot's HEARTBEAT stopped for "
            f"{watch.gap_s():.1f} s during the attempt (vehicle restarted?)",
            step="heartbeat",
        )
    if report.tour_id != setup.tour_id:
        raise LinkError(
            f"tour report: asked for tour {setup.tour_id}, got {report.tour_id}", step="tour report"
        )
    check_node_count(report, len(setup.node_params))
    if components is not None:
        components.check(setup.tour_id, setup.nodes, setup.node_ids, nonce=nonce)
    if flight_watch is not None and not flight_watch.flown:
        raise LinkError(
            f"tour report: tour {setup.tour_id} reported before the GCS saw it "
            "flown (no MISSION_ITEM_REACHED / MISSION_CURRENT of the tour start "
            "and end): refused",
            step="tour report",
        )
    # The radio reports nodes in its own order; the learner reads them in the mission's.
    report = setup.nodes.in_mission_order(report)
    if bounds is not None:
        check_report(
            report, bounds, flight_watch.observation() if flight_watch is not None else None
        )
    if report.aborted:
        raise TourAborted(
            f"tour {setup.tour_id}: the vehicle aborted it (length {report.length_m:.1f} m)",
            step="tour report",
        )
    return FlightResult(
        report=report,
        pushed_node_params=nodes,
        pushed_radio_params=radio,
        wall_start_s=wall_start_s,
        wall_end_s=wall_end_s,
        ended_by=progress.ended_by,
    )
