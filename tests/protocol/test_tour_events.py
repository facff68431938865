"""Tour events that arrive while another transaction holds the link are not waited for again.

A scripted link (no socket, no clock): ``run`` plays the start commands and, as a vehicle would
while they are in flight, delivers the whole short tour and its report to the listeners. Then
``follow_tour`` must end at once on the logged MISSION_ITEM_REACHED(last) and ``fetch_report``
must assemble the logged report and only ACK it, without a request or any wait.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import pytest

from ferry_gcs.errors import LinkTimeout
from ferry_gcs.mavlink.machine import Machine, Timeouts
from ferry_gcs.mavlink.messages import (
    FerryTourNode,
    FerryTourReportAck,
    FerryTourSummary,
    Message,
    MissionCurrent,
    MissionItemReached,
    SysStatus,
)
from ferry_gcs.mavlink.vehicle import VehicleClient
from protocol.peer import READY, vmsg

RADIO = (1, 191)


class _ScriptedLink:
    url = "scripted"

    def __init__(self, during_start: list[Message]) -> None:
        self.during_start = during_start
        self.listeners: list[Callable[[Message], None]] = []
        self.sent: list[Message] = []
        self.machines: list[str] = []
        self.recv_waits: list[float] = []

    def add_listener(self, listener: Callable[[Message], None]) -> None:
        self.listeners.append(listener)

    def send(self, msg: Message) -> None:
        self.sent.append(msg)

    def send_all(self, msgs: Any) -> None:
        self.sent.extend(msgs)

    def run(self, machine: Machine[Any], *, timeout_s: float | None = None) -> Any:
        self.machines.append(machine.what)
        self.send_all(machine.start())
        if machine.what == "arm":
            for msg in self.during_start:  # the tour flies and ends before the arm ACK
                for listener in self.listeners:
                    listener(msg)
        machine._finish(0)  # the command's ACK (the command machines are tested elsewhere)
        return machine.result

    def drain(self, limit: int = 64) -> int:
        return 0  # nothing more is buffered

    def recv(self, types: Any, timeout_s: float) -> Message | None:
        self.recv_waits.append(timeout_s)
        raise AssertionError("the client waited for an event it had already seen")

    def vehicle_alive(self, within_s: float, who: Any) -> bool:
        return True


def _report(tour_id: int) -> list[Message]:
    summary = vmsg(
        FerryTourSummary,
        src=RADIO,
        target_system=0,
        target_component=0,
        tour_id=tour_id,
        length_m=61.5,
        duration_s=61.5,
        d_max_m=-1.0,
        flags=4,
        node_count=1,
    )
    node = vmsg(
        FerryTourNode,
        src=RADIO,
        target_system=0,
        target_component=0,
        tour_id=tour_id,
        node_index=0,
        node_count=1,
        node_component=25,
        energy_j=4712.5,
        delivered_bits=20.0,
        req_bits=20.0,
        eligibility_p_target=-0.75,
        eligibility_rt=0.125,
    )
    return [summary, node]


def _client(events: list[Message]) -> tuple[VehicleClient, _ScriptedLink]:
    link = _ScriptedLink(events)
    client = VehicleClient(link, timeouts=Timeouts(ack_s=0.3))  # type: ignore[arg-type]
    client.mission_count = 4  # home, a, one loiter, c
    for listener in link.listeners:  # pre-arm checks passed: arming needs no wait
        listener(vmsg(SysStatus, **READY))
    return client, link


def test_a_tour_that_ended_during_the_start_commands_is_followed_without_waiting() -> None:
    events = [
        vmsg(MissionItemReached, seq=1),
        vmsg(MissionCurrent, seq=2, mission_state=3),
        vmsg(MissionItemReached, seq=2),
        vmsg(MissionItemReached, seq=3),
        vmsg(MissionCurrent, seq=3, mission_state=5),
        *_report(8),
    ]
    client, link = _client(events)
    assert client.start_tour() == "auto_arm"
    assert link.machines == ["set mission current 1", "set mode 10", "arm"]
    seen: list[Message] = []
    progress = client.follow_tour(5.0, seen.append, tour_id=8)
    assert (progress.ended_by, progress.reached) == ("item_reached", (1, 2, 3))
    assert [type(m).__name__ for m in seen] == [
        "MissionItemReached",
        "MissionCurrent",
        "MissionItemReached",
        "MissionItemReached",
    ]
    report = client.fetch_report(8)
    assert (report.tour_id, report.length_m, report.nodes[0].energy_j) == (8, 61.5, 4712.5)
    assert report.nodes[0].eligibility == (-0.75, 0.125)
    assert link.recv_waits == [] and len(link.machines) == 3  # no report request was run
    ack = link.sent[-1]
    assert isinstance(ack, FerryTourReportAck) and ack.tour_id == 8


def test_the_report_of_another_tour_does_not_end_the_follow() -> None:
    client, link = _client([vmsg(MissionItemReached, seq=1), *_report(7)])
    client.start_tour()
    link.recv = lambda types, timeout_s: None  # type: ignore[method-assign]
    ticks = iter(range(100))
    client._clock = lambda: float(next(ticks))  # one "second" per look at the clock
    with pytest.raises(LinkTimeout, match=r"item 3 not reached within 5 s \(current item -1\)"):
        client.follow_tour(5.0, tour_id=8)
