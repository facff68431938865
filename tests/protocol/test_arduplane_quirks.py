"""The ground station handles each measured ArduPlane 4.6 behaviour on purpose (docs/SITL.md,
"The ArduPlane personality"; docs/OPERATIONS.md, "Against ArduPlane's own SITL").

Read-back compare modulo the INT/non-INT frame pair and at ArduPlane's storage precision (and
still catching real differences); a refused MISSION_COUNT (NO_SPACE) retried; the pre-arm
wait bounded with one clear line; a refused stream interval asked again slower; on the ground
or not. Scripted links and a fake clock: no sockets, no sleeping.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace
from typing import Any

import pytest

from ferry_gcs.daemon.session import POSITION_FALLBACK_S, _request_position_stream
from ferry_gcs.errors import LinkTimeout, MissionRejected
from ferry_gcs.geo import GeoOrigin
from ferry_gcs.mavlink.codec import MissionTour, mismatches, stored_param, tour_to_items
from ferry_gcs.mavlink.commands import CommandRejected
from ferry_gcs.mavlink.machine import Machine, Timeouts
from ferry_gcs.mavlink.messages import (
    GlobalPositionInt,
    Heartbeat,
    Message,
    StatusText,
    SysStatus,
)
from ferry_gcs.mavlink.vehicle import VehicleClient
from protocol.peer import READY, vmsg

ORIGIN = GeoOrigin(lat_deg=40.1306, lon_deg=-105.2444, alt_m=1700.0)
TOUR = MissionTour(
    origin=ORIGIN,
    start_m=(-360.0, 0.0),
    waypoints_m=((2.0, 81.0),),
    end_m=(360.0, 0.0),
    loiter_radius_m=51.566,
    altitude_m=100.0,
    acceptance_radius_m=18.0,
)


def _as_arduplane_reads_back(items: tuple) -> tuple:
    """What ArduPlane 4.6.2 answers a download of ``items`` with (measured): home overwritten,
    frame 3 for 6, NAV_WAYPOINT radii as bytes, loiter radii in whole metres."""
    out = [replace(items[0], frame=0, z=1700.0, x=items[0].x + 3)]  # home overwritten
    for it in items[1:]:
        out.append(
            replace(
                it,
                frame=3,
                param2=float(int(it.param2)),
                param3=float(int(it.param3)) if it.command == 17 else it.param3,
            )
        )
    return tuple(out)


def test_read_back_compare_allows_arduplane_storage_and_catches_real_differences() -> None:
    sent = tour_to_items(TOUR)
    assert sent[2].param3 == 51.566 and sent[1].param2 == sent[3].param2 == 18.0
    held = _as_arduplane_reads_back(sent)
    assert held[2].param3 == 51.0 and held[2].frame == 3
    assert mismatches(sent, held) == []
    # ... but a frame other than the twin, a radius off by a metre or more, a moved item are.
    assert mismatches(sent, (*held[:2], replace(held[2], frame=0), held[3])) == [
        "item 2 frame: sent 6, got 0"
    ]
    assert mismatches(sent, (*held[:2], replace(held[2], param3=50.0), held[3])) == [
        "item 2 param3: sent 51.566, got 50.0"
    ]
    assert mismatches(sent, (*held[:2], replace(held[2], param3=-51.0), held[3])) == [
        "item 2 param3: sent 51.566, got -51.0"
    ]  # the direction is not storage precision
    assert mismatches(sent, (held[0], replace(held[1], x=held[1].x + 2), *held[2:])) != []
    assert stored_param(16, "param2", 300.0) == 255.0 and stored_param(16, "param1", 0.5) == 0.5


class _Link:
    """Scripted: ``script[what]`` says how each run of a machine ends; recv advances the clock."""

    url = "scripted"

    def __init__(
        self, clock: list[float], script: dict[str, Callable[[Machine[Any]], Any]] | None = None
    ) -> None:
        self.clock = clock
        self.script = script or {}
        self.listeners: list[Callable[[Message], None]] = []
        self.runs: list[str] = []
        self.arrivals: list[tuple[float, Message]] = []

    def add_listener(self, listener: Callable[[Message], None]) -> None:
        self.listeners.append(listener)

    def deliver(self, msg: Message) -> None:
        for listener in self.listeners:
            listener(msg)

    def send(self, msg: Message) -> None:
        pass

    def send_all(self, msgs: Any) -> None:
        pass

    def run(self, machine: Machine[Any], *, timeout_s: float | None = None) -> Any:
        self.runs.append(machine.what)
        machine.start()
        action = self.script.get(machine.what)
        if action is not None:
            return action(machine)
        machine._finish(0)
        return machine.result

    def recv(self, types: Any, timeout_s: float) -> Message | None:
        self.clock[0] += max(timeout_s, 0.0)
        while self.arrivals and self.arrivals[0][0] <= self.clock[0]:
            self.deliver(self.arrivals.pop(0)[1])
        return None


def _client(link: _Link, **kw: Any) -> VehicleClient:
    client = VehicleClient(link, timeouts=Timeouts(ack_s=0.3), clock=lambda: link.clock[0], **kw)  # type: ignore[arg-type]
    link.deliver(vmsg(Heartbeat, type=1, autopilot=3, base_mode=1, custom_mode=0))
    return client


def test_a_mission_count_refused_with_no_space_after_boot_is_retried() -> None:
    refusals = [2]

    def upload(machine: Machine[Any]) -> Any:
        if refusals[0]:
            refusals[0] -= 1
            raise MissionRejected(4, "mission upload: count")
        machine._finish(4)
        return 4

    link = _Link([0.0], {"mission upload": upload})
    client = _client(link)
    client.upload_mission(tour_to_items(TOUR), verify=False)
    assert link.runs == ["mission upload"] * 3 and link.clock[0] == pytest.approx(2.0)
    # Still refused after busy_retry_s: the refusal is the error; another result is at once.
    refusals[0] = 99
    with pytest.raises(MissionRejected):
        client.upload_mission(tour_to_items(TOUR), verify=False)
    assert link.clock[0] == pytest.approx(2.0 + 10.0)

    def invalid(machine: Machine[Any]) -> Any:
        raise MissionRejected(5, "mission upload: item 2")

    link2 = _Link([0.0], {"mission upload": invalid})
    with pytest.raises(MissionRejected):
        _client(link2).upload_mission(tour_to_items(TOUR), verify=False)
    assert link2.runs == ["mission upload"]


def _refusing(
    refusals: dict[str, int], code: int, *, upload: Any, download: Any
) -> dict[str, Callable[[Machine[Any]], Any]]:
    """A ``_Link`` script: each mission upload / download is refused with ``code`` while its
    count in ``refusals`` lasts (one per run), then ends with ``upload`` / ``download``."""

    def run_of(what: str, result: Any) -> Callable[[Machine[Any]], Any]:
        def run(machine: Machine[Any]) -> Any:
            if refusals[what]:
                refusals[what] -= 1
                raise MissionRejected(code, what)
            machine._finish(result)
            return result

        return run

    return {
        "mission upload": run_of("mission upload", upload),
        "mission download": run_of("mission download", download),
    }


def test_transfers_denied_while_another_upload_is_open_are_retried() -> None:
    """ArduPlane DENIES a download, and another peer's upload, while an upload is open, until
    8 s after its last item (MissionItemProtocol): retried once a second for busy_retry_s."""
    denials = {"mission upload": 3, "mission download": 5}
    items = tour_to_items(TOUR)
    link = _Link([0.0], _refusing(denials, 14, upload=4, download=items))  # MAV_MISSION_DENIED
    client = _client(link)
    assert client.upload_mission(items, verify=False) is not None
    assert link.runs == ["mission upload"] * 4 and link.clock[0] == pytest.approx(3.0)
    assert client.download_mission() == items
    assert link.runs[4:] == ["mission download"] * 6 and link.clock[0] == pytest.approx(8.0)
    # Denied for longer than busy_retry_s: the denial is the error, after 10 s.
    denials["mission download"] = 99
    with pytest.raises(MissionRejected):
        client.download_mission()
    assert link.clock[0] == pytest.approx(8.0 + 10.0)

    # The OPERATION_CANCELLED that ends an upload we abandoned before a restart (addressed to
    # our ids) can land in our next transfer: not its answer, so retried like a DENIED.
    cancelled = {"mission upload": 1, "mission download": 1}
    link2 = _Link([0.0], _refusing(cancelled, 15, upload=4, download=items))  # OPERATION_CANCELLED
    restarted = _client(link2)
    assert restarted.download_mission() == items
    assert restarted.upload_mission(items, verify=False) is not None
    assert link2.runs == ["mission download"] * 2 + ["mission upload"] * 2
    assert link2.clock[0] == pytest.approx(2.0)

    # A download refused otherwise (NO_SPACE means nothing there) is not retried.
    def no_space(machine: Machine[Any]) -> Any:
        raise MissionRejected(4, "mission download")

    link3 = _Link([0.0], {"mission download": no_space})
    with pytest.raises(MissionRejected):
        _client(link3).download_mission()
    assert link3.runs == ["mission download"]


def _status(healthy: bool) -> SysStatus:
    fields = dict(READY)
    if not healthy:
        fields["onboard_control_sensors_health"] = 0
    return vmsg(SysStatus, **fields)  # type: ignore[return-value]


def test_arm_waits_for_the_prearm_bit_then_arms_once() -> None:
    link = _Link([0.0])
    client = _client(link)
    link.deliver(_status(healthy=False))
    link.arrivals = [(22.5, _status(healthy=True))]  # ArduPlane: ~23 s after boot
    client.start_tour()
    assert link.clock[0] >= 22.5 and link.runs.count("arm") == 1


def test_prearm_never_passing_fails_with_one_line_naming_the_reason() -> None:
    link = _Link([0.0])
    client = _client(link, prearm_timeout_s=30.0)
    link.deliver(_status(healthy=False))
    link.deliver(vmsg(StatusText, severity=3, text="PreArm: GPS 1: Bad fix"))
    with pytest.raises(LinkTimeout) as err:
        client.arm()
    assert str(err.value) == (
        "arm: the autopilot's pre-arm checks did not pass within 30 s "
        "(SYS_STATUS pre-arm bit clear; last: 'PreArm: GPS 1: Bad fix')"
    )
    assert "arm" not in link.runs and "\n" not in str(err.value)


def test_without_sys_status_it_arms_after_a_short_wait_and_retries_a_failed_arm() -> None:
    fails = [2]

    def arm(machine: Machine[Any]) -> Any:
        if fails[0]:
            fails[0] -= 1
            raise CommandRejected(400, 4, "arm")
        machine._finish(0)
        return 0

    link = _Link([0.0], {"arm": arm})
    client = _client(link)
    client.arm()  # no SYS_STATUS (SRn_EXT_STAT = 0): 3 s, then arm; FAILED twice, retried
    assert link.runs == ["arm"] * 3 and link.clock[0] == pytest.approx(3.0 + 2.0)


def test_on_ground_is_disarmed_near_home_height() -> None:
    link = _Link([0.0])
    client = _client(link)
    assert not client.on_ground(100.0)  # no position yet: treated as airborne
    link.deliver(
        vmsg(GlobalPositionInt, time_boot_ms=1, lat=0, lon=0, alt=1700_000, relative_alt=120)
    )
    assert client.on_ground(100.0) and client.on_ground(3.0)
    link.deliver(
        vmsg(GlobalPositionInt, time_boot_ms=2, lat=0, lon=0, alt=1703_000, relative_alt=3000)
    )
    assert not client.on_ground(3.0) and client.on_ground(100.0)
    link.deliver(vmsg(Heartbeat, type=1, autopilot=3, base_mode=129, custom_mode=11))
    assert not client.on_ground(100.0)  # armed: flying
    assert not client.take_off(100.0, timeout_s=60.0) and link.runs == []


def test_a_refused_stream_interval_is_asked_again_slower() -> None:
    asked: list[float] = []

    def interval(machine: Machine[Any]) -> Any:
        asked.append(machine._message.param2 * 1e-6)  # type: ignore[attr-defined]
        if len(asked) == 1:
            raise CommandRejected(511, 2, "set interval of message 33")
        machine._finish(0)
        return 0

    link = _Link([0.0], {"set interval of message 33": interval})
    client = _client(link)
    assert _request_position_stream(client, 0.02) == POSITION_FALLBACK_S
    assert asked == pytest.approx([0.02, POSITION_FALLBACK_S])
