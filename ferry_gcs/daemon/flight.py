"""Flying one tour over MAVLink: push params, upload + verify, start, follow, fetch the report.

``fly_tour(vehicle, setup)`` is the one call the daemon makes per attempt. ``vehicle`` is a
``Vehicle``: ``ferry_gcs.mavlink.VehicleClient``, ``SplitVehicle`` (two links) or a test's
scripted one. Every failure is a ``LinkError`` whose ``step`` (and message) says which step
failed; the daemon then aborts the attempt without learning and retries it.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import TypeVar

from ferry_gcs.daemon.node_checks import ReportComponents
from ferry_gcs.daemon.tour_setup import TourSetup
from ferry_gcs.daemon.vehicle import Vehicle
from ferry_gcs.errors import LinkError
from ferry_gcs.learning.trial import TourReport

__all__ = ["FlightResult", "HeartbeatWatch", "TourAborted", "Vehicle", "fly_tour"]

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


def fly_tour(vehicle: Vehicle, setup: TourSetup, *, tour_timeout_s: float,
             wall_clock: Callable[[], float] = time.time, watch: HeartbeatWatch | None = None,
             heartbeat_loss_s: float = 3.0, components: ReportComponents | None = None
             ) -> FlightResult:
    """Take off if on the ground, hold, push, upload (verified), start, follow, collect.

    ``components`` (attached to the report's link) checks each FERRY_TOUR_NODE's
    ``node_component`` against ``setup.nodes``; a mismatch is a ``LinkError``.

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
    radio = step("radio params", lambda: vehicle.push_radio_params(setup.radio_params))
    step("mission upload", lambda: vehicle.upload_mission(setup.items))
    wall_start_s = wall_clock()
    if components is not None:
        # This tour's records come from now on (a retry re-flies the same TOUR_ID).
        components.reset()
    how = step("start", vehicle.start_tour)
    log.debug("tour %d started (%s)", setup.tour_id, how)
    progress = step("follow", lambda: vehicle.follow_tour(tour_timeout_s, tour_id=setup.tour_id))
    wall_end_s = wall_clock()
    report = step("tour report", lambda: vehicle.fetch_report(setup.tour_id))
    if watch is not None and watch.gap_s() > heartbeat_loss_s:
        raise LinkError(f"tour {setup.tour_id}: the autopilot's HEARTBEAT stopped for "
                        f"{watch.gap_s():.1f} s during the attempt (vehicle restarted?)",
                        step="heartbeat")
    if report.tour_id != setup.tour_id:
        raise LinkError(f"tour report: asked for tour {setup.tour_id}, got {report.tour_id}",
                        step="tour report")
    if len(report.nodes) != len(setup.node_params):
        raise LinkError(f"tour report: {len(report.nodes)} nodes, the mission has "
                        f"{len(setup.node_params)}", step="tour report")
    if components is not None:
        components.check(setup.tour_id, setup.nodes, setup.node_ids)
    # The radio reports nodes in its own order; the learner reads them in the mission's.
    report = setup.nodes.in_mission_order(report)
    if report.aborted:
        raise TourAborted(f"tour {setup.tour_id}: the vehicle aborted it "
                          f"(length {report.length_m:.1f} m)", step="tour report")
    return FlightResult(report=report, pushed_node_params=nodes, pushed_radio_params=radio,
                        wall_start_s=wall_start_s, wall_end_s=wall_end_s,
                        ended_by=progress.ended_by)
