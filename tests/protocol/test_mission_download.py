"""MissionDownload, MissionClear and MissionSetCurrent against scripted vehicles."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from ferry_gcs.errors import LinkTimeout, MissionRejected, ProtocolViolation
from ferry_gcs.mavlink.commands import CommandRejected
from ferry_gcs.mavlink.machine import Timeouts
from ferry_gcs.mavlink.messages import (
    CommandAck,
    CommandLong,
    MissionAck,
    MissionClearAll,
    MissionCount,
    MissionCurrent,
    MissionRequestInt,
    MissionRequestList,
    Target,
)
from ferry_gcs.mavlink.mission_protocol import MissionClear, MissionDownload, MissionSetCurrent
from protocol.peer import MissionVehicle, pump, record, vmsg
from protocol.test_mission_upload import ITEMS

AP = Target(system=1, component=1)


def _item_from_vehicle(seq: int):
    return replace(
        ITEMS[seq], src_system=1, src_component=1, target_system=255, target_component=190
    )


def test_clean_download_requests_each_seq_and_acks() -> None:
    machine = MissionDownload(target=AP)
    trace = pump(machine, MissionVehicle(stored=[record(i) for i in ITEMS]))
    assert machine.result == tuple(record(i) for i in ITEMS)
    assert isinstance(trace.up[0], MissionRequestList)
    assert [m.seq for m in trace.up if isinstance(m, MissionRequestInt)] == [0, 1, 2, 3, 4, 5]
    assert isinstance(trace.up[-1], MissionAck) and trace.up[-1].type == 0


def test_lossy_download_with_seeded_drops_is_exact() -> None:
    rng = np.random.default_rng(7)
    machine = MissionDownload(target=AP, timeouts=Timeouts(max_retries=50))
    trace = pump(
        machine,
        MissionVehicle(stored=[record(i) for i in ITEMS]),
        drop=lambda d, m: bool(rng.random() < 0.3),
    )
    assert machine.result == tuple(record(i) for i in ITEMS)
    assert trace.gcs_timeouts > 0


def test_empty_mission_downloads_as_empty_and_is_acked() -> None:
    machine = MissionDownload(target=AP)
    machine.start()
    out = machine.on_message(vmsg(MissionCount, count=0))
    assert machine.result == () and isinstance(out[0], MissionAck) and out[0].type == 0


def test_duplicate_and_out_of_order_items() -> None:
    machine = MissionDownload(target=AP)
    machine.start()
    (ask,) = machine.on_message(vmsg(MissionCount, count=3))
    assert ask.seq == 0 and machine.timeout_s == 0.25
    assert machine.on_message(vmsg(MissionCount, count=3)) == []  # answer to a re-sent list
    (ask,) = machine.on_message(_item_from_vehicle(1))  # unrequested, kept
    assert ask.seq == 0
    (ask,) = machine.on_message(_item_from_vehicle(0))
    assert ask.seq == 2  # 1 is already in
    assert machine.on_message(_item_from_vehicle(0)) == []  # duplicate
    (ack,) = machine.on_message(_item_from_vehicle(2))
    assert isinstance(ack, MissionAck) and [i.seq for i in machine.result] == [0, 1, 2]


def test_silence_after_count_rerequests_exactly_max_retries_times() -> None:
    machine = MissionDownload(target=AP)
    machine.start()
    machine.on_message(vmsg(MissionCount, count=4))
    resent = [machine.on_timeout() for _ in range(5)]
    assert [m.seq for (m,) in resent] == [0] * 5
    with pytest.raises(LinkTimeout, match="mission download"):
        machine.on_timeout()


def test_a_stale_error_ack_during_the_read_back_is_ignored() -> None:
    # ArduPlane answers an upload's duplicate last item ERROR after its ACK: it lands here.
    vehicle = MissionVehicle(stored=[record(i) for i in ITEMS])
    machine = MissionDownload(target=AP)
    machine.start()
    assert machine.on_message(vmsg(MissionAck, type=1)) == []
    machine.on_message(vmsg(MissionCount, count=len(ITEMS)))
    assert machine.on_message(vmsg(MissionAck, type=1)) == [] and not machine.done
    for seq in range(len(ITEMS)):
        (reply,) = vehicle.handle(vmsg(MissionRequestInt, seq=seq, src=(255, 190), to=(1, 1)))
        machine.on_message(reply)
    assert machine.done and machine.result == tuple(record(i) for i in ITEMS)


def test_error_ack_and_out_of_range_item() -> None:
    machine = MissionDownload(target=AP)
    machine.start()
    with pytest.raises(MissionRejected) as err:
        machine.on_message(vmsg(MissionAck, type=14))
    assert err.value.result == 14 and err.value.stage == "mission download"
    machine = MissionDownload(target=AP)
    machine.start()
    machine.on_message(vmsg(MissionCount, count=2))
    with pytest.raises(ProtocolViolation, match="seq 4 outside"):
        machine.on_message(_item_from_vehicle(4))


def test_download_ignores_other_components() -> None:
    machine = MissionDownload(target=AP)
    machine.start()
    assert machine.on_message(vmsg(MissionCount, src=(1, 191), count=2)) == []


def test_clear() -> None:
    vehicle = MissionVehicle(stored=[record(i) for i in ITEMS])
    machine = MissionClear(target=AP)
    trace = pump(machine, vehicle)
    assert vehicle.stored == [] and [type(m) for m in trace.up] == [MissionClearAll]
    machine = MissionClear(target=AP)
    machine.start()
    with pytest.raises(MissionRejected, match="mission clear: MAV_MISSION_RESULT=14"):
        machine.on_message(vmsg(MissionAck, type=14))


def test_set_current_by_command_ack_or_mission_current() -> None:
    machine = MissionSetCurrent(1, target=AP)
    (cmd,) = machine.start()
    assert isinstance(cmd, CommandLong) and cmd.command == 224 and cmd.param1 == 1.0
    assert machine.on_message(vmsg(MissionCurrent, seq=3)) == []  # not yet
    machine.on_message(vmsg(CommandAck, command=224, result=0))
    assert machine.done
    machine = MissionSetCurrent(2, target=AP)
    machine.start()
    machine.on_message(vmsg(MissionCurrent, seq=2))
    assert machine.done and machine.result == -1


def test_set_current_refused_and_resent_with_confirmation() -> None:
    machine = MissionSetCurrent(9, target=AP)
    machine.start()
    assert [m.confirmation for (m,) in (machine.on_timeout(), machine.on_timeout())] == [1, 2]
    with pytest.raises(CommandRejected, match=r"set mission current 9.*MAV_RESULT=4 FAILED"):
        machine.on_message(vmsg(CommandAck, command=224, result=4))
