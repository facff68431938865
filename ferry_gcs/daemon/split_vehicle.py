"""Two links, one vehicle: a real autopilot plus a separate ``ferry-sitl field`` (radio, nodes).

With ``--field-connect`` the autopilot link carries the mission, start and follow; the field link
carries the node and radio params and the tour report. ``SplitVehicle`` routes each
``VehicleClient`` call to the link that has the component.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence

from ferry_gcs.learning.trial import TourReport
from ferry_gcs.mavlink.flavour import Flavour
from ferry_gcs.mavlink.messages import FerryTourNode, Heartbeat, Message, MissionItemInt
from ferry_gcs.mavlink.nodes import NodeDirectory
from ferry_gcs.mavlink.vehicle import TourProgress, VehicleClient

__all__ = ["SplitVehicle"]


class SplitVehicle:
    """A ``Vehicle`` of two clients: ``autopilot`` flies, ``field`` serves and reports."""

    def __init__(self, *, autopilot: VehicleClient, field: VehicleClient) -> None:
        self.autopilot = autopilot
        self.field = field

    @property
    def flavour(self) -> Flavour:
        """The autopilot's."""
        return self.autopilot.flavour

    def wait_vehicle(self, timeout_s: float) -> Heartbeat:
        """The autopilot's HEARTBEAT (the field only answers once the autopilot flies)."""
        return self.autopilot.wait_vehicle(timeout_s)

    def discover_nodes(self) -> NodeDirectory | None:
        """The node components are on the field link."""
        return self.field.discover_nodes()

    def push_node_params(self, component: int, values: Mapping[str, float]) -> dict[str, float]:
        return self.field.push_node_params(component, values)

    def push_radio_params(self, values: Mapping[str, float]) -> dict[str, float]:
        return self.field.push_radio_params(values)

    def take_off(self, altitude_m: float, timeout_s: float) -> bool:
        return self.autopilot.take_off(altitude_m, timeout_s)

    def hold(self) -> None:
        self.autopilot.hold()

    def upload_mission(self, items: Sequence[MissionItemInt]) -> tuple[MissionItemInt, ...]:
        return self.autopilot.upload_mission(items)

    def start_tour(self) -> str:
        # The field link is not read while the autopilot flies: whatever waits in it now is
        # from before this tour (a killed run's report, heartbeats); read it away so that the
        # report fetched after the flight can only be this flight's.
        self.field.drain_link()
        return self.autopilot.start_tour()

    def follow_tour(
        self,
        timeout_s: float,
        on_event: Callable[[Message], None] | None = None,
        *,
        tour_id: int | None = None,
        nonce: int | None = None,
    ) -> TourProgress:
        # The report arrives on the field link, so the autopilot link ends on the last item.
        return self.autopilot.follow_tour(timeout_s, on_event, tour_id=None)

    def fetch_report(self, tour_id: int, *, nonce: int | None = None) -> TourReport:
        return self.field.fetch_report(tour_id, nonce=nonce)

    def drain(self) -> None:
        """Both links."""
        self.autopilot.drain()
        self.field.drain()

    def on_autopilot(self, callback: Callable[[Message], None]) -> bool:
        """The autopilot's messages (on the autopilot link)."""
        return self.autopilot.on_autopilot(callback)

    def on_heartbeat(self, callback: Callable[[], None]) -> bool:
        """The autopilot's heartbeats (on the autopilot link)."""
        return self.autopilot.on_heartbeat(callback)

    def on_report_node(self, callback: Callable[[FerryTourNode], None]) -> bool:
        """The radio's records (on the field link)."""
        return self.field.on_report_node(callback)
