"""``Vehicle``: the one interface the daemon flies through (no duck typing at the seam).

``ferry_gcs.mavlink.VehicleClient`` (one link), ``ferry_gcs.daemon.split_vehicle.SplitVehicle``
(autopilot and field on two links) and the tests' scripted vehicles implement all of it; the
daemon never asks a vehicle whether it has a method or a link.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Protocol

from ferry_gcs.learning.trial import TourReport
from ferry_gcs.mavlink.flavour import Flavour
from ferry_gcs.mavlink.messages import FerryTourNode, Message, MissionItemInt
from ferry_gcs.mavlink.nodes import NodeDirectory
from ferry_gcs.mavlink.vehicle import TourProgress

__all__ = ["Vehicle"]


class Vehicle(Protocol):
    """Everything the daemon asks of a vehicle: ``ferry_gcs.mavlink.VehicleClient``,
    ``SplitVehicle`` and the tests' scripted vehicles all implement all of it.

    Every call that talks to the vehicle raises ``LinkError`` when it fails.
    """

    @property
    def flavour(self) -> Flavour:
        """The autopilot's mission layout and modes (ArduPilot until a HEARTBEAT says PX4)."""
        ...

    def wait_vehicle(self, timeout_s: float) -> object:
        """Return once the autopilot is heard (``LinkTimeout`` after ``timeout_s``)."""
        ...

    def discover_nodes(self) -> NodeDirectory | None:
        """Node id → component (FERRY_NODE_INFO); None when no node answers (map by position)."""
        ...

    def take_off(self, altitude_m: float, timeout_s: float) -> bool:
        """From the ground: NAV_TAKEOFF to ``altitude_m``; False (nothing done) if airborne."""
        ...

    def hold(self) -> None:
        """Park the aircraft (LOITER) before anything of the next tour changes on board."""
        ...

    def push_node_params(self, component: int, values: Mapping[str, float]) -> dict[str, float]:
        """Set a node's params; the values as echoed (REAL32)."""
        ...

    def push_radio_params(self, values: Mapping[str, float]) -> dict[str, float]:
        """Set the ferry radio's params; the values as echoed."""
        ...

    def upload_mission(self, items: Sequence[MissionItemInt]) -> object:
        """Upload (and verify) the tour's mission items."""
        ...

    def start_tour(self) -> str:
        """Start the uploaded tour; how it was started."""
        ...

    def follow_tour(
        self,
        timeout_s: float,
        on_event: Callable[[Message], None] | None = None,
        *,
        tour_id: int | None = None,
        nonce: int | None = None,
    ) -> TourProgress:
        """Return once the tour's last item is reached (``LinkTimeout`` after ``timeout_s``);
        a FERRY_TOUR_SUMMARY of ``tour_id`` carrying ``nonce`` may end it once the tour was
        seen in progress and heading for its last item."""
        ...

    def fetch_report(self, tour_id: int, *, nonce: int | None = None) -> TourReport:
        """The radio's report of ``tour_id`` (nodes in radio order), assembled only from
        records carrying the attempt's ``nonce`` (None: any)."""
        ...

    def drain(self) -> None:
        """Read what the links already hold, without waiting (the listeners see each)."""
        ...

    def on_autopilot(self, callback: Callable[[Message], None]) -> bool:
        """Call ``callback(msg)`` on every message of the autopilot (the daemon's flight
        watch); False when the vehicle has no link to hear one on."""
        ...

    def on_heartbeat(self, callback: Callable[[], None]) -> bool:
        """Call ``callback()`` on each autopilot HEARTBEAT; False when the vehicle has no link
        to hear one on (a scripted vehicle): nothing is registered."""
        ...

    def on_report_node(self, callback: Callable[[FerryTourNode], None]) -> bool:
        """Call ``callback(record)`` on each FERRY_TOUR_NODE from the ferry radio; False when
        the vehicle has no link to hear one on."""
        ...
