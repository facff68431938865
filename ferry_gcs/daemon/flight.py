"""Flying one tour over MAVLink: push params, upload + verify, start, follow, fetch the report.

``fly_tour(vehicle, setup)`` is the one call the daemon makes per attempt. ``vehicle`` is a
``ferry_gcs.mavlink.VehicleClient`` (or anything with the same methods: tests script one). Every
failure is a ``LinkError`` whose message says which step failed; the daemon then aborts the
attempt without learning and retries it.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass
from typing import Any, Protocol

from ferry_gcs.daemon.node_checks import ReportComponents
from ferry_gcs.daemon.tour_setup import TourSetup
from ferry_gcs.errors import LinkError
from ferry_gcs.learning.trial import TourReport

__all__ = ["FlightResult", "HeartbeatWatch", "TourAborted", "Vehicle", "fly_tour"]

log = logging.getLogger(__name__)


class Vehicle(Protocol):
    """What ``fly_tour`` needs of a vehicle (``ferry_gcs.mavlink.VehicleClient``).

    ``hold()`` (mode LOITER before the upload) is used when the vehicle has it; scripted test
    vehicles without a mode may leave it out.
    """

    def wait_vehicle(self, timeout_s: float) -> Any: ...
    # Optional: discover_nodes() -> NodeDirectory | None (FERRY_NODE_INFO); without it the
    # daemon maps nodes by position.
    def push_node_params(self, component: int, values: dict[str, float]) -> dict[str, float]: ...
    def push_radio_params(self, values: dict[str, float]) -> dict[str, float]: ...
    def upload_mission(self, items: Any) -> Any: ...
    def start_tour(self) -> str: ...
    def follow_tour(self, timeout_s: float, on_event: Any = None, *,
                    tour_id: int | None = None) -> Any: ...
    def fetch_report(self, tour_id: int) -> TourReport: ...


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


def _step(what: str, fn: Any, *args: Any, **kwargs: Any) -> Any:
    # Prefix the failing step so the operator reads "upload: ..." and not a bare timeout.
    try:
        return fn(*args, **kwargs)
    except (LinkError, ValueError) as exc:
        raise LinkError(f"{what}: {exc}") from exc


class HeartbeatWatch:
    """The longest gap between the autopilot's HEARTBEATs since ``reset`` [s].

    A vehicle that restarts between the param push and the flight would fly the tour with its
    default params; a gap longer than the heartbeat-loss limit anywhere in the attempt
    therefore aborts it, whichever step was running.
    """

    def __init__(self, vehicle: Any, clock: Any = time.monotonic) -> None:
        self._clock = clock
        self._target = getattr(vehicle, "autopilot", None)
        self._last_s = clock()
        self.max_gap_s = 0.0
        link = getattr(vehicle, "link", None)
        self.attached = link is not None and self._target is not None
        if self.attached:
            link.add_listener(self._on_message)

    def _on_message(self, msg: Any) -> None:
        if (type(msg).__name__ == "Heartbeat" and msg.src_system == self._target.system
                and msg.src_component == self._target.component):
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
             wall_clock: Any = time.time, watch: HeartbeatWatch | None = None,
             heartbeat_loss_s: float = 3.0, components: ReportComponents | None = None
             ) -> FlightResult:
    """Hold, push, upload (verified), start, follow and collect one tour.

    ``components`` (attached to the report's link) checks each FERRY_TOUR_NODE's
    ``node_component`` against ``setup.nodes``; a mismatch is a ``LinkError``.

    Raises
    ------
    LinkError
        Any step failed (refused param or mission, lost heartbeat, watchdog, missing report).
    TourAborted
        The report came back with the ABORTED flag.
    """
    hold = getattr(vehicle, "hold", None)
    if hold is not None:
        # Park the aircraft (LOITER) before anything of the next tour changes on board.
        _step("hold", hold)
    nodes = {comp: _step(f"node {comp} params", vehicle.push_node_params, comp, values)
             for comp, values in setup.node_params.items()}
    radio = _step("radio params", vehicle.push_radio_params, setup.radio_params)
    _step("mission upload", vehicle.upload_mission, setup.items)
    wall_start_s = wall_clock()
    if components is not None:
        # This tour's records come from now on (a retry re-flies the same TOUR_ID).
        components.reset()
    how = _step("start", vehicle.start_tour)
    log.debug("tour %d started (%s)", setup.tour_id, how)
    progress = _step("follow", vehicle.follow_tour, tour_timeout_s, tour_id=setup.tour_id)
    wall_end_s = wall_clock()
    report = _step("tour report", vehicle.fetch_report, setup.tour_id)
    if watch is not None and watch.gap_s() > heartbeat_loss_s:
        raise LinkError(f"tour {setup.tour_id}: the autopilot's HEARTBEAT stopped for "
                        f"{watch.gap_s():.1f} s during the attempt (vehicle restarted?)")
    if report.tour_id != setup.tour_id:
        raise LinkError(f"tour report: asked for tour {setup.tour_id}, got {report.tour_id}")
    if len(report.nodes) != len(setup.node_params):
        raise LinkError(f"tour report: {len(report.nodes)} nodes, the mission has "
                        f"{len(setup.node_params)}")
    if components is not None:
        components.check(setup.tour_id, setup.nodes, setup.node_ids)
    # The radio reports nodes in its own order; the learner reads them in the mission's.
    report = setup.nodes.in_mission_order(report)
    if report.aborted:
        raise TourAborted(f"tour {setup.tour_id}: the vehicle aborted it "
                          f"(length {report.length_m:.1f} m)")
    return FlightResult(report=report, pushed_node_params=nodes, pushed_radio_params=radio,
                        wall_start_s=wall_start_s, wall_end_s=wall_end_s,
                        ended_by=str(getattr(progress, "ended_by", "")))
