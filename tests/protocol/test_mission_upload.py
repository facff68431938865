"""MissionUpload driven by scripted vehicles: loss, duplicates, order, NACKs, silence."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from ferry_gcs.errors import LinkTimeout, MissionRejected, ProtocolViolation
from ferry_gcs.geo import GeoOrigin
from ferry_gcs.mavlink.codec import MissionTour, tour_to_items
from ferry_gcs.mavlink.machine import Timeouts
from ferry_gcs.mavlink.messages import (
    MissionAck,
    MissionCount,
    MissionItemInt,
    MissionRequest,
    MissionRequestInt,
    Target,
)
from ferry_gcs.mavlink.mission_protocol import MissionUpload
from protocol.peer import MissionVehicle, drop_first, pump, record, vmsg

AP = Target(system=1, component=1)
TOUR = MissionTour(
    origin=GeoOrigin(lat_deg=-27.4698, lon_deg=153.0251, alt_m=100.0),
    start_m=(-20.0, 0.0),
    waypoints_m=((1.5, -2.0), (10.0, 4.0), (30.0, 30.0)),
    end_m=(20.0, 0.0),
    loiter_radius_m=2.865,
    altitude_m=3.0,
)
ITEMS = tour_to_items(TOUR)  # home, a, 3 loiters, c: 6 items


def _seqs(msgs: list) -> list[int]:
    return [m.seq for m in msgs if isinstance(m, MissionItemInt)]


def test_clean_upload_sends_count_then_each_item_once() -> None:
    vehicle = MissionVehicle()
    machine = MissionUpload(ITEMS, target=AP)
    trace = pump(machine, vehicle)
    assert machine.result == 6
    assert isinstance(trace.up[0], MissionCount) and trace.up[0].count == 6
    assert _seqs(trace.up) == [0, 1, 2, 3, 4, 5]
    assert vehicle.stored == [record(i) for i in ITEMS]
    assert all(m.target_system == 1 and m.target_component == 1 for m in trace.up)


def test_count_zero_is_a_clear() -> None:
    vehicle = MissionVehicle(stored=list(ITEMS))
    machine = MissionUpload([], target=AP)
    trace = pump(machine, vehicle)
    assert machine.result == 0 and vehicle.stored == []
    assert [type(m) for m in trace.up] == [MissionCount] and trace.up[0].count == 0


@pytest.mark.parametrize(
    "direction, kind, seq",
    [
        ("up", MissionItemInt, 2),  # an item lost: the vehicle re-requests it
        ("down", MissionRequestInt, 3),  # a request lost: the vehicle's timer re-requests
        ("up", MissionCount, None),  # the count lost: the GCS's 1.5 s timer re-sends it
    ],
)
def test_single_loss_is_recovered(direction: str, kind: type, seq: int | None) -> None:
    drop, dropped = drop_first(
        lambda d, m: d == direction and isinstance(m, kind) and getattr(m, "seq", None) == seq
    )
    vehicle = MissionVehicle()
    machine = MissionUpload(ITEMS, target=AP)
    trace = pump(machine, vehicle, drop=drop, vehicle_timer=kind is not MissionCount)
    assert len(dropped) == 1 and machine.result == 6
    assert vehicle.stored == [record(i) for i in ITEMS]
    if kind is MissionItemInt:
        assert _seqs(trace.up) == [0, 1, 2, 2, 3, 4, 5]


def test_lost_final_ack_resends_last_item_and_vehicle_re_acks() -> None:
    drop, dropped = drop_first(lambda d, m: d == "down" and isinstance(m, MissionAck))
    vehicle = MissionVehicle()
    machine = MissionUpload(ITEMS, target=AP)
    trace = pump(machine, vehicle, drop=drop)
    assert len(dropped) == 1 and trace.gcs_timeouts == 1
    assert _seqs(trace.up) == [0, 1, 2, 3, 4, 5, 5]
    assert machine.done


def test_lost_final_ack_then_error_ends_the_upload_unconfirmed() -> None:
    # ArduPlane answers the re-sent last item MISSION_ERROR: it took the mission, but only a
    # read-back can tell; the machine finishes unconfirmed instead of raising.
    drop, dropped = drop_first(lambda d, m: d == "down" and isinstance(m, MissionAck))
    vehicle = MissionVehicle(reack_last_item=False)
    machine = MissionUpload(ITEMS, target=AP)
    trace = pump(machine, vehicle, drop=drop)
    assert len(dropped) == 1 and trace.gcs_timeouts == 1
    assert _seqs(trace.up) == [0, 1, 2, 3, 4, 5, 5]
    assert machine.done and machine.result == 6 and machine.confirmed is False
    assert vehicle.stored == [record(i) for i in ITEMS]


def test_error_on_the_first_sending_of_the_last_item_is_a_rejection() -> None:
    # Not after a timeout's re-send: a real refusal of the item, raised with its stage.
    machine = MissionUpload(ITEMS, target=AP)
    machine.start()
    machine.on_message(vmsg(MissionRequestInt, seq=5))
    with pytest.raises(MissionRejected, match="item 5"):
        machine.on_message(vmsg(MissionAck, type=1))


def test_a_stale_error_before_the_first_item_is_ignored() -> None:
    # The previous upload's duplicate item answered ERROR, arriving after our COUNT.
    machine = MissionUpload(ITEMS, target=AP)
    machine.start()
    assert machine.on_message(vmsg(MissionAck, type=1)) == [] and not machine.done
    assert _seqs(machine.on_message(vmsg(MissionRequestInt, seq=0))) == [0]


def test_an_ack_after_the_resend_is_confirmed() -> None:
    machine = MissionUpload(ITEMS, target=AP)
    machine.start()
    machine.on_message(vmsg(MissionRequestInt, seq=5))
    assert _seqs(machine.on_timeout()) == [5]
    machine.on_message(vmsg(MissionAck, type=0))
    assert machine.done and machine.confirmed is True


def test_lossy_link_with_seeded_drops_still_uploads_exactly() -> None:
    rng = np.random.default_rng(12345)
    vehicle = MissionVehicle()
    machine = MissionUpload(ITEMS, target=AP, timeouts=Timeouts(max_retries=50))
    trace = pump(machine, vehicle, drop=lambda d, m: bool(rng.random() < 0.3))
    assert vehicle.stored == [record(i) for i in ITEMS]
    assert len(trace.up) > 7  # loss happened and was repaired


def test_out_of_order_and_duplicate_requests_get_the_requested_item() -> None:
    machine = MissionUpload(ITEMS, target=AP)
    machine.start()
    assert _seqs(machine.on_message(vmsg(MissionRequestInt, seq=2))) == [2]
    assert _seqs(machine.on_message(vmsg(MissionRequestInt, seq=0))) == [0]
    assert _seqs(machine.on_message(vmsg(MissionRequestInt, seq=0))) == [0]
    out = machine.on_message(vmsg(MissionRequestInt, seq=5))
    assert out == [replace(ITEMS[5], target_system=1, target_component=1)]
    assert machine.on_message(vmsg(MissionAck, type=0)) == [] and machine.result == 6


def test_legacy_mission_request_is_answered_with_mission_item_int() -> None:
    machine = MissionUpload(ITEMS, target=AP)
    machine.start()
    out = machine.on_message(vmsg(MissionRequest, seq=1))
    assert len(out) == 1 and isinstance(out[0], MissionItemInt) and out[0].seq == 1
    assert out[0].x == ITEMS[1].x


def test_denied_raises_mission_rejected_with_stage() -> None:
    machine = MissionUpload(ITEMS, target=AP)
    machine.start()
    with pytest.raises(MissionRejected) as err:
        machine.on_message(vmsg(MissionAck, type=14))
    assert err.value.result == 14 and err.value.stage == "mission upload: count"


def test_error_after_an_item_names_the_item() -> None:
    machine = MissionUpload(ITEMS, target=AP)
    machine.start()
    machine.on_message(vmsg(MissionRequestInt, seq=0))
    machine.on_message(vmsg(MissionRequestInt, seq=1))
    with pytest.raises(MissionRejected, match=r"mission upload: item 1: MAV_MISSION_RESULT=12"):
        machine.on_message(vmsg(MissionAck, type=12))  # INVALID_PARAM7 (altitude)


def test_invalid_sequence_is_not_final() -> None:
    machine = MissionUpload(ITEMS, target=AP)
    machine.start()
    for seq in range(3):
        machine.on_message(vmsg(MissionRequestInt, seq=seq))
    assert _seqs(machine.on_timeout()) == [2] and machine.retries == 1
    before = machine.progress
    assert machine.on_message(vmsg(MissionAck, type=13)) == []
    # Alive and receiving: the wait is re-armed, the retries start again, item 2 is what a
    # timeout re-sends.
    assert not machine.done and machine.progress == before + 1 and machine.retries == 0
    assert _seqs(machine.resend) == [2]
    for seq in range(3, 6):
        assert _seqs(machine.on_message(vmsg(MissionRequestInt, seq=seq))) == [seq]
    machine.on_message(vmsg(MissionAck, type=0))
    assert machine.result == 6


def test_nacks_keep_an_impatient_upload_alive_until_the_vehicle_asks_again() -> None:
    # ArduPlane re-requests after 1 s; a GCS with ack_s 0.25 s and 2 retries re-sends item 1
    # four times meanwhile, each NACKed INVALID_SEQUENCE: it must not give up.
    machine = MissionUpload(ITEMS, target=AP, timeouts=Timeouts(ack_s=0.25, max_retries=2))
    machine.start()
    machine.on_message(vmsg(MissionRequestInt, seq=0))
    machine.on_message(vmsg(MissionRequestInt, seq=1))  # item 1 taken; request 2 lost
    for _ in range(4):
        assert _seqs(machine.on_timeout()) == [1]
        machine.on_message(vmsg(MissionAck, type=13))
    for seq in range(2, 6):
        assert _seqs(machine.on_message(vmsg(MissionRequestInt, seq=seq))) == [seq]
    machine.on_message(vmsg(MissionAck, type=0))
    assert machine.result == 6
    # Without the NACKs the same silence ends the upload after its 2 retries.
    silent = MissionUpload(ITEMS, target=AP, timeouts=Timeouts(ack_s=0.25, max_retries=2))
    silent.start()
    silent.on_message(vmsg(MissionRequestInt, seq=0))
    silent.on_timeout()
    silent.on_timeout()
    with pytest.raises(LinkTimeout, match="after 2 retries"):
        silent.on_timeout()


@pytest.mark.parametrize("retries", [5, 2, 0])
def test_silence_times_out_after_exactly_the_configured_retries(retries: int) -> None:
    machine = MissionUpload(ITEMS, target=AP, timeouts=Timeouts(max_retries=retries))
    sent = machine.start()
    assert machine.timeout_s == 1.5
    for _ in range(retries):
        sent += machine.on_timeout()
    with pytest.raises(LinkTimeout, match=f"after {retries} retries"):
        machine.on_timeout()
    assert len(sent) == retries + 1 and all(isinstance(m, MissionCount) for m in sent)


def test_silence_after_an_item_resends_that_item() -> None:
    machine = MissionUpload(ITEMS, target=AP)
    machine.start()
    machine.on_message(vmsg(MissionRequestInt, seq=0))
    machine.on_message(vmsg(MissionRequestInt, seq=1))
    assert _seqs(machine.on_timeout()) == [1]
    assert machine.retries == 1
    machine.on_message(vmsg(MissionRequestInt, seq=2))
    assert machine.retries == 0  # progress resets the budget


@pytest.mark.parametrize(
    "src, to",
    [
        ((2, 1), (255, 190)),  # another system
        ((1, 191), (255, 190)),  # another component
        ((1, 1), (254, 190)),  # for another GCS
        ((1, 1), (255, 191)),
    ],
)
def test_messages_not_from_the_target_or_not_for_us_are_ignored(src, to) -> None:
    machine = MissionUpload(ITEMS, target=AP)
    machine.start()
    before = machine.progress
    assert machine.on_message(vmsg(MissionRequestInt, src=src, to=to, seq=0)) == []
    assert machine.on_message(vmsg(MissionAck, src=src, to=to, type=14)) == []
    assert machine.progress == before and not machine.done


def test_broadcast_addressing_is_accepted() -> None:
    machine = MissionUpload(ITEMS, target=AP)
    machine.start()
    assert _seqs(machine.on_message(vmsg(MissionRequestInt, to=(0, 0), seq=0))) == [0]


def test_mission_type_is_carried_and_other_types_ignored() -> None:
    machine = MissionUpload(ITEMS[:2], target=AP, mission_type=2)
    (count,) = machine.start()
    assert count.mission_type == 2
    assert machine.on_message(vmsg(MissionRequestInt, seq=0, mission_type=0)) == []
    (item,) = machine.on_message(vmsg(MissionRequestInt, seq=0, mission_type=2))
    assert item.mission_type == 2


def test_protocol_violations() -> None:
    machine = MissionUpload(ITEMS, target=AP)
    machine.start()
    with pytest.raises(ProtocolViolation, match="seq 6 of a 6-item"):
        machine.on_message(vmsg(MissionRequestInt, seq=6))
    machine = MissionUpload(ITEMS, target=AP)
    machine.start()
    machine.on_message(vmsg(MissionRequestInt, seq=0))
    with pytest.raises(ProtocolViolation, match="ACCEPTED after only 1 of 6"):
        machine.on_message(vmsg(MissionAck, type=0))


def test_items_must_be_in_seq_order() -> None:
    with pytest.raises(ValueError, match="item 1 has seq 2"):
        MissionUpload([ITEMS[0], ITEMS[2]], target=AP)
