"""ArduPilot vs PX4 at the GCS edge: mode encodings (hand-written values), the tour mission per
flavour (roundtrip, read-back check), and VehicleClient's detection and start per flavour."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace
from typing import Any

import pytest

from ferry_gcs.geo import GeoOrigin
from ferry_gcs.mavlink import commands
from ferry_gcs.mavlink.codec import (
    MissionTour,
    items_to_tour,
    mismatches,
    tour_to_items,
    vehicle_items,
)
from ferry_gcs.mavlink.flavour import (
    Flavour,
    FlightMode,
    custom_mode,
    do_set_mode_params,
    first_tour_seq,
    flavour_of,
    px4_custom_mode,
)
from ferry_gcs.mavlink.machine import Machine, Timeouts
from ferry_gcs.mavlink.messages import (
    CommandLong,
    Heartbeat,
    Message,
    MissionCount,
    SysStatus,
    Target,
)
from ferry_gcs.mavlink.vehicle import VehicleClient
from protocol.peer import READY, vmsg

AP = Target(system=1, component=1)
ORIGIN = GeoOrigin(lat_deg=-27.4698, lon_deg=153.0251, alt_m=100.0)
TOUR = MissionTour(
    origin=ORIGIN,
    start_m=(-20.0, 0.0),
    waypoints_m=((5.0, 12.0), (30.5, -7.25)),
    end_m=(20.0, 0.0),
    loiter_radius_m=3.0,
    altitude_m=3.0,
    clockwise=False,
)


def test_custom_modes_match_hand_computed_words() -> None:
    # PX4: main_mode << 16 | sub_mode << 24 with AUTO = 4, MISSION = 4, LOITER = 3:
    # 4 * 65536 + 4 * 16777216 = 262144 + 67108864 = 67371008 (0x04040000);
    # 4 * 65536 + 3 * 16777216 = 262144 + 50331648 = 50593792 (0x03040000).
    assert custom_mode(Flavour.PX4, FlightMode.AUTO) == 67371008 == 0x04040000
    assert custom_mode(Flavour.PX4, FlightMode.LOITER) == 50593792 == 0x03040000
    assert (
        custom_mode(Flavour.ARDUPILOT, FlightMode.AUTO),
        custom_mode(Flavour.ARDUPILOT, FlightMode.LOITER),
    ) == (10, 12)
    assert px4_custom_mode(1, 0) == 65536  # MANUAL
    with pytest.raises(ValueError):
        px4_custom_mode(256, 0)


def test_do_set_mode_params_and_the_command_on_the_wire() -> None:
    assert do_set_mode_params(Flavour.PX4, FlightMode.AUTO) == (1.0, 4.0, 4.0)
    assert do_set_mode_params(Flavour.PX4, FlightMode.LOITER) == (1.0, 4.0, 3.0)
    assert do_set_mode_params(Flavour.ARDUPILOT, FlightMode.AUTO) == (1.0, 10.0, 0.0)
    assert do_set_mode_params(Flavour.ARDUPILOT, FlightMode.LOITER) == (1.0, 12.0, 0.0)
    (px4,) = commands.set_flight_mode(FlightMode.LOITER, Flavour.PX4, target=AP).start()
    assert isinstance(px4, CommandLong)
    assert (px4.command, px4.param1, px4.param2, px4.param3, px4.param4) == (
        176,
        1.0,
        4.0,
        3.0,
        0.0,
    )
    (plane,) = commands.set_flight_mode(FlightMode.AUTO, Flavour.ARDUPILOT, target=AP).start()
    assert (plane.command, plane.param1, plane.param2, plane.param3) == (176, 1.0, 10.0, 0.0)


def test_flavour_from_the_heartbeat_autopilot_field() -> None:
    assert flavour_of(12) is Flavour.PX4
    assert [flavour_of(a) for a in (3, 0, 8)] == [Flavour.ARDUPILOT] * 3
    assert (first_tour_seq(Flavour.ARDUPILOT), first_tour_seq(Flavour.PX4)) == (1, 0)


def test_px4_tour_mission_has_no_home_and_roundtrips() -> None:
    ardu = tour_to_items(TOUR)
    px4 = tour_to_items(TOUR, flavour=Flavour.PX4)
    assert len(ardu) == 5 and len(px4) == 4  # home, a, 2 loiters, c / a, 2 loiters, c
    assert [it.seq for it in px4] == [0, 1, 2, 3]
    assert [it.command for it in px4] == [16, 17, 17, 16]
    assert px4 == vehicle_items(ardu, Flavour.PX4)
    assert vehicle_items(ardu, Flavour.ARDUPILOT) == ardu
    assert all(
        (a.x, a.y, a.z, a.param3) == (b.x, b.y, b.z, b.param3)
        for a, b in zip(ardu[1:], px4, strict=True)
    )
    for flavour, items in ((Flavour.ARDUPILOT, ardu), (Flavour.PX4, px4)):
        back = items_to_tour(items, origin=ORIGIN, flavour=flavour)
        assert back.start_m == pytest.approx(TOUR.start_m, abs=0.01)
        assert back.end_m == pytest.approx(TOUR.end_m, abs=0.01)
        for got, want in zip(back.waypoints_m, TOUR.waypoints_m, strict=True):
            assert got == pytest.approx(want, abs=0.01)
        assert (back.loiter_radius_m, back.altitude_m, back.clockwise) == (3.0, 3.0, False)
    with pytest.raises(ValueError, match="NAV_WAYPOINT"):
        items_to_tour(px4, origin=ORIGIN)  # read as ArduPilot: a loiter would be "a"


def test_px4_read_back_compares_seq_0() -> None:
    px4 = tour_to_items(TOUR, flavour=Flavour.PX4)
    moved = (replace(px4[0], x=px4[0].x + 5), *px4[1:])
    assert mismatches(px4, moved, flavour=Flavour.PX4) == [
        f"item 0 x: sent {px4[0].x}, got {px4[0].x + 5}"
    ]
    assert mismatches(px4, moved) == []  # ArduPilot's rule skips seq 0 (home)


class _ScriptedLink:
    """Plays every machine as accepted; records what was sent and which machines ran."""

    url = "scripted"

    def __init__(self) -> None:
        self.listeners: list[Callable[[Message], None]] = []
        self.sent: list[Message] = []
        self.machines: list[str] = []

    def add_listener(self, listener: Callable[[Message], None]) -> None:
        self.listeners.append(listener)

    def deliver(self, msg: Message) -> None:
        for listener in self.listeners:
            listener(msg)

    def send(self, msg: Message) -> None:
        self.sent.append(msg)

    def send_all(self, msgs: Any) -> None:
        self.sent.extend(msgs)

    def run(self, machine: Machine[Any], *, timeout_s: float | None = None) -> Any:
        self.machines.append(machine.what)
        self.send_all(machine.start())
        machine._finish(0)
        return machine.result


def _client(autopilot: int, custom: int, *, armed: bool) -> tuple[VehicleClient, _ScriptedLink]:
    link = _ScriptedLink()
    client = VehicleClient(link, timeouts=Timeouts(ack_s=0.3))  # type: ignore[arg-type]
    link.deliver(
        vmsg(
            Heartbeat,
            type=1,
            autopilot=autopilot,
            base_mode=1 | (128 if armed else 0),
            custom_mode=custom,
        )
    )
    link.deliver(vmsg(SysStatus, **READY))  # pre-arm checks passed: arming needs no wait
    return client, link


def _commands(link: _ScriptedLink) -> list[tuple[float, ...]]:
    return [
        (m.command, m.param1, m.param2, m.param3) for m in link.sent if isinstance(m, CommandLong)
    ]


def test_px4_client_holds_uploads_and_starts_in_px4_terms() -> None:
    client, link = _client(12, 0x03040000, armed=False)
    assert client.flavour is Flavour.PX4
    client.hold()
    client.upload_mission(tour_to_items(TOUR), verify=False)
    assert client.start_tour() == "auto_arm"
    counts = [m.count for m in link.sent if isinstance(m, MissionCount)]
    assert counts == [4] and client.mission_count == 4  # a, 2 loiters, c: no home
    assert _commands(link) == [
        (176, 1.0, 4.0, 3.0),  # AUTO.LOITER
        (224, 0.0, 0.0, 0.0),  # current = a (seq 0)
        (176, 1.0, 4.0, 4.0),  # AUTO.MISSION
        (400, 1.0, 0.0, 0.0),
    ]  # arm


def test_armed_in_px4_auto_mission_starts_with_mission_start() -> None:
    client, link = _client(12, 0x04040000, armed=True)
    assert client.start_tour() == "mission_start"
    assert _commands(link) == [(300, 0.0, 0.0, 0.0)]
    # An ArduPilot heartbeat with PX4's word is not "AUTO" (and vice versa).
    plane, _ = _client(3, 0x04040000, armed=True)
    assert plane.flavour is Flavour.ARDUPILOT and plane.start_tour() == "auto_arm"


def test_ardupilot_client_keeps_home_and_plane_modes() -> None:
    client, link = _client(3, 12, armed=False)
    client.hold()
    client.upload_mission(tour_to_items(TOUR), verify=False)
    assert client.start_tour() == "auto_arm"
    assert [m.count for m in link.sent if isinstance(m, MissionCount)] == [5]
    assert _commands(link) == [
        (176, 1.0, 12.0, 0.0),
        (224, 1.0, 0.0, 0.0),
        (176, 1.0, 10.0, 0.0),
        (400, 1.0, 0.0, 0.0),
    ]
