"""The vehicle-side mission protocol, driven by scripted GCS messages (no sockets, fake clock)."""

from __future__ import annotations

import math
from types import SimpleNamespace

from sitl_sim.vehicle.mission_items import CMD, MissionItem, Result
from sitl_sim.vehicle.mission_server import MissionServer
from sitl_sim.vehicle.personality import ARDUPLANE

GCS = (255, 190)
OTHER = (254, 190)
HOME = MissionItem(seq=0, frame=0, command=CMD.NAV_WAYPOINT, x=-354000000, y=1490000000, z=584.0)


def msg(kind: str, **fields: object) -> SimpleNamespace:
    ns = SimpleNamespace(mission_type=0, **fields)
    ns.get_type = lambda: kind
    return ns


def item_msg(seq: int, **over: object) -> SimpleNamespace:
    base = dict(
        seq=seq,
        frame=6,
        command=CMD.NAV_WAYPOINT,
        current=0,
        autocontinue=1,
        param1=0.0,
        param2=0.0,
        param3=0.0,
        param4=0.0,
        x=-353600000 - seq,
        y=1491600000 + seq,
        z=3.0,
    )
    base.update(over)
    return msg("MISSION_ITEM_INT", **base)


class Clock:
    def __init__(self) -> None:
        self.t_s = 100.0

    def __call__(self) -> float:
        return self.t_s


def server() -> tuple[MissionServer, Clock]:
    clock = Clock()
    return MissionServer(home=lambda: HOME, clock=clock, retry_s=0.25, abandon_s=5.0), clock


def names(out: list) -> list[tuple[str, object]]:
    return [(o.name, o.fields.get("seq", o.fields.get("type"))) for o in out]


def upload(ms: MissionServer, n: int, src=GCS) -> list:
    out = ms.on_message(msg("MISSION_COUNT", count=n), src)
    for seq in range(n):
        out = ms.on_message(item_msg(seq), src)
    return out


def test_upload_then_download_returns_home_at_zero_and_items_as_sent() -> None:
    ms, _ = server()
    assert names(ms.on_message(msg("MISSION_COUNT", count=3), GCS)) == [("mission_request_int", 0)]
    assert names(ms.on_message(item_msg(0), GCS)) == [("mission_request_int", 1)]
    assert names(ms.on_message(item_msg(1), GCS)) == [("mission_request_int", 2)]
    assert names(ms.on_message(item_msg(2), GCS)) == [("mission_ack", Result.ACCEPTED)]
    count = ms.on_message(msg("MISSION_REQUEST_LIST"), GCS)
    assert count[0].fields["count"] == 3
    got = [ms.on_message(msg("MISSION_REQUEST_INT", seq=s), GCS)[0].fields for s in range(3)]
    # Item 0 reads back as home (ArduPilot), not what was uploaded there.
    assert (got[0]["x"], got[0]["y"]) == (HOME.x, HOME.y)
    assert [(g["x"], g["y"]) for g in got[1:]] == [
        (-353600001, 1491600001),
        (-353600002, 1491600002),
    ]
    assert ms.version == 1


def test_out_of_order_and_duplicate_items_are_dropped_and_re_requested() -> None:
    ms, _ = server()
    ms.on_message(msg("MISSION_COUNT", count=3), GCS)
    ms.on_message(item_msg(0), GCS)
    assert names(ms.on_message(item_msg(2), GCS)) == [("mission_request_int", 1)]
    assert names(ms.on_message(item_msg(0), GCS)) == [("mission_request_int", 1)]
    ms.on_message(item_msg(1), GCS)
    assert names(ms.on_message(item_msg(2), GCS)) == [("mission_ack", Result.ACCEPTED)]
    # The GCS missed the ACK and repeats the last item: re-ACK, no error.
    assert names(ms.on_message(item_msg(2), GCS)) == [("mission_ack", Result.ACCEPTED)]
    assert len(ms.items) == 3


def test_arduplane_answers_a_repeated_last_item_error_and_keeps_the_mission() -> None:
    clock = Clock()
    ms = MissionServer(home=lambda: HOME, clock=clock, reack_last_item=False)
    ms.on_message(msg("MISSION_COUNT", count=2), GCS)
    ms.on_message(item_msg(0), GCS)
    assert names(ms.on_message(item_msg(1), GCS)) == [("mission_ack", Result.ACCEPTED)]
    held = ms.items
    # ArduPlane 4.6.2 (GCS_Common.cpp handle_mission_item): not receiving, so MISSION_ERROR.
    assert names(ms.on_message(item_msg(1), GCS)) == [("mission_ack", Result.ERROR)]
    assert ms.items == held


def test_second_uploader_is_denied_and_first_finishes() -> None:
    ms, _ = server()
    ms.on_message(msg("MISSION_COUNT", count=2), GCS)
    assert names(ms.on_message(msg("MISSION_COUNT", count=5), OTHER)) == [
        ("mission_ack", Result.DENIED)
    ]
    assert names(ms.on_message(item_msg(0), OTHER)) == [("mission_ack", Result.DENIED)]
    assert names(ms.on_message(msg("MISSION_REQUEST_LIST"), OTHER)) == [
        ("mission_ack", Result.DENIED)
    ]
    ms.on_message(item_msg(0), GCS)
    assert names(ms.on_message(item_msg(1), GCS)) == [("mission_ack", Result.ACCEPTED)]


def arduplane_server() -> tuple[MissionServer, Clock]:
    """ArduPlane 4.6.2: re-request after 1 s, cancel 8 s after the last item, its protocol."""
    clock = Clock()
    ms = MissionServer(
        home=lambda: HOME,
        clock=clock,
        retry_s=ARDUPLANE.upload_retry_s,
        abandon_s=ARDUPLANE.upload_timeout_s,
        arduplane_protocol=ARDUPLANE.arduplane_mission_protocol,
    )
    return ms, clock


def typed(kind: str, mission_type: int, **fields: object) -> SimpleNamespace:
    m = msg(kind, **fields)
    m.mission_type = mission_type
    return m


def test_an_open_upload_denies_every_download_until_8_s_after_its_last_item() -> None:
    # ArduPlane (MissionItemProtocol): while receiving, a list or item request is DENIED
    # whoever asks, the uploader itself too; the upload ends 8 s after its last item.
    ms, clock = arduplane_server()
    upload(ms, 2)
    ms.on_message(msg("MISSION_COUNT", count=3), GCS)
    clock.t_s += 3.0
    assert names(ms.on_message(item_msg(0), GCS)) == [("mission_request_int", 1)]
    denied = [("mission_ack", Result.DENIED)]
    for src in (GCS, OTHER):
        assert names(ms.on_message(msg("MISSION_REQUEST_LIST"), src)) == denied
        assert names(ms.on_message(msg("MISSION_REQUEST_INT", seq=0), src)) == denied
        # The legacy request has no such check in 4.6.2: answered from the store.
        assert names(ms.on_message(msg("MISSION_REQUEST", seq=0), src)) == [("mission_item", 0)]
    # Another peer's COUNT is DENIED and does not keep the upload open.
    clock.t_s += 7.0
    assert names(ms.on_message(msg("MISSION_COUNT", count=1), OTHER)) == denied
    # Keyed by mission type: fence and rally lists are answered meanwhile (count 0).
    for mtype in (1, 2):
        (count,) = ms.on_message(typed("MISSION_REQUEST_LIST", mtype), OTHER)
        assert (count.name, count.fields["count"], count.fields["mission_type"]) == (
            "mission_count",
            0,
            mtype,
        )
    assert names(ms.poll()) == [("mission_request_int", 1)]  # re-requested after 1 s
    clock.t_s += 0.9  # 7.9 s after item 0: still open
    assert ms.busy and names(ms.on_message(msg("MISSION_REQUEST_LIST"), GCS)) == denied
    clock.t_s += 0.2  # 8.1 s
    assert names(ms.poll()) == [("mission_ack", Result.OPERATION_CANCELLED)]
    # Item 0 was written in place, but equal to the old one: the store did not change.
    assert not ms.busy and ms.version == 1
    for src in (GCS, OTHER):
        count = ms.on_message(msg("MISSION_REQUEST_LIST"), src)
        assert [(o.name, o.fields["count"]) for o in count] == [("mission_count", 2)]
    assert ms.poll() == []  # nothing left to re-request or cancel


def test_a_restarted_uploader_gets_through_at_once_another_peer_after_the_timeout() -> None:
    # A GCS restarted mid-upload with the same ids: its COUNT restarts the upload at once.
    ms, clock = arduplane_server()
    ms.on_message(msg("MISSION_COUNT", count=4), GCS)
    ms.on_message(item_msg(0), GCS)
    clock.t_s += 5.0
    assert names(upload(ms, 3)) == [("mission_ack", Result.ACCEPTED)]
    # Version 1 was the abandoned upload's item 0, written in place (ArduPlane) at the restart.
    assert len(ms.items) == 3 and ms.version == 2
    # One with other ids is DENIED until 8 s after the abandoned upload's last item.
    ms.on_message(msg("MISSION_COUNT", count=4), GCS)
    clock.t_s += 1.0
    ms.on_message(item_msg(0), GCS)
    clock.t_s += 7.5
    assert names(ms.on_message(msg("MISSION_COUNT", count=2), OTHER)) == [
        ("mission_ack", Result.DENIED)
    ]
    assert names(ms.on_message(msg("MISSION_CLEAR_ALL"), OTHER)) == [("mission_ack", Result.DENIED)]
    clock.t_s += 0.6
    assert names(ms.poll()) == [("mission_ack", Result.OPERATION_CANCELLED)]
    assert names(upload(ms, 2, src=OTHER)) == [("mission_ack", Result.ACCEPTED)]
    assert len(ms.items) == 2 and ms.version == 3
    # The uploader's CLEAR_ALL ends its own upload and clears.
    ms.on_message(msg("MISSION_COUNT", count=4), GCS)
    assert names(ms.on_message(msg("MISSION_CLEAR_ALL"), GCS)) == [("mission_ack", 0)]
    assert not ms.busy and len(ms.items) == 1


def test_repeated_count_from_the_uploader_restarts() -> None:
    ms, _ = server()
    ms.on_message(msg("MISSION_COUNT", count=4), GCS)
    ms.on_message(item_msg(0), GCS)
    assert names(ms.on_message(msg("MISSION_COUNT", count=2), GCS)) == [("mission_request_int", 0)]
    assert names(upload(ms, 2)) == [("mission_ack", Result.ACCEPTED)]
    assert len(ms.items) == 2
    # Refused after boot (NO_SPACE), a COUNT still ends the uploader's open upload.
    ms.on_message(msg("MISSION_COUNT", count=4), GCS)
    ms.busy_until_s = math.inf
    assert names(ms.on_message(msg("MISSION_COUNT", count=4), GCS)) == [
        ("mission_ack", Result.NO_SPACE)
    ]
    assert not ms.busy


def test_bad_items_are_refused_with_their_code_and_the_old_mission_survives() -> None:
    cases = [
        (dict(command=31000), Result.UNSUPPORTED),
        (dict(frame=11), Result.UNSUPPORTED_FRAME),
        (dict(x=910_000_000), Result.INVALID_PARAM5_X),
        (dict(y=-1_800_000_001), Result.INVALID_PARAM6_Y),
        (dict(z=math.nan), Result.INVALID_PARAM7),
        (dict(command=CMD.NAV_LOITER_TURNS, param1=-2.0), Result.INVALID_PARAM1),
        (dict(command=CMD.NAV_LOITER_UNLIM, param3=math.nan), Result.INVALID_PARAM3),
        (dict(command=CMD.DO_CHANGE_SPEED, frame=2, param2=-5.0), Result.INVALID_PARAM2),
    ]
    for over, code in cases:
        ms, _ = server()
        upload(ms, 3)
        before = ms.items
        ms.on_message(msg("MISSION_COUNT", count=3), GCS)
        ms.on_message(item_msg(0), GCS)
        assert names(ms.on_message(item_msg(1, **over), GCS)) == [("mission_ack", code)], over
        assert ms.items == before and not ms.busy


def test_lost_items_are_re_requested_then_the_upload_is_abandoned() -> None:
    ms, clock = server()
    ms.on_message(msg("MISSION_COUNT", count=2), GCS)
    assert ms.poll() == []
    clock.t_s += 0.3
    assert names(ms.poll()) == [("mission_request_int", 0)]
    clock.t_s += 0.1
    assert ms.poll() == []  # retry_s not yet elapsed since that resend
    clock.t_s += 5.0
    assert names(ms.poll()) == [("mission_ack", Result.OPERATION_CANCELLED)]
    assert not ms.busy and len(ms.items) == 1


def test_clear_legacy_request_and_fence() -> None:
    ms, _ = server()
    upload(ms, 3)
    legacy = ms.on_message(msg("MISSION_REQUEST", seq=1), GCS)[0]
    assert legacy.name == "mission_item" and legacy.fields["x"] == -353600001 * 1e-7
    assert names(ms.on_message(msg("MISSION_REQUEST_INT", seq=3), GCS)) == [
        ("mission_ack", Result.INVALID_SEQUENCE)
    ]
    fence = msg("MISSION_COUNT", count=4)
    fence.mission_type = 1
    assert names(ms.on_message(fence, GCS)) == [("mission_ack", Result.UNSUPPORTED)]
    assert names(ms.on_message(msg("MISSION_CLEAR_ALL"), GCS)) == [("mission_ack", 0)]
    assert len(ms.items) == 1 and ms.version == 2


def test_legacy_item_upload_rounds_degrees_to_e7() -> None:
    ms, _ = server()
    ms.on_message(msg("MISSION_COUNT", count=2), GCS)
    ms.on_message(item_msg(0), GCS)
    m = item_msg(1, x=-35.36000004, y=149.16000006)
    m.get_type = lambda: "MISSION_ITEM"
    assert names(ms.on_message(m, GCS)) == [("mission_ack", 0)]
    assert (ms.items[1].x, ms.items[1].y) == (-353600000, 1491600001)


def xs(ms: MissionServer) -> list[int]:
    """The stored items' x after home (each test item's x names its upload and seq)."""
    return [it.x for it in ms.items[1:]]


def test_arduplane_nacks_a_stray_item_and_asks_again_on_its_timer() -> None:
    ms, clock = arduplane_server()
    assert names(ms.on_message(msg("MISSION_COUNT", count=3), GCS)) == [("mission_request_int", 0)]
    assert names(ms.on_message(item_msg(0), GCS)) == [("mission_request_int", 1)]
    nack = [("mission_ack", Result.INVALID_SEQUENCE)]
    assert names(ms.on_message(item_msg(2), GCS)) == nack  # ahead
    assert names(ms.on_message(item_msg(0), GCS)) == nack  # the duplicate of an item taken
    # The seq is checked before the sender: another peer's stray item is NACKed too, its
    # item with the expected seq DENIED.
    assert names(ms.on_message(item_msg(0), OTHER)) == nack
    assert names(ms.on_message(item_msg(1), OTHER)) == [("mission_ack", Result.DENIED)]
    clock.t_s += 0.9
    assert ms.poll() == []  # no request went out for the stray items
    clock.t_s += 0.1
    assert names(ms.poll()) == [("mission_request_int", 1)]
    ms.on_message(item_msg(1), GCS)
    assert names(ms.on_message(item_msg(2), GCS)) == [("mission_ack", Result.ACCEPTED)]
    assert xs(ms) == [-353600001, -353600002]


def test_arduplane_keeps_what_an_unfinished_upload_wrote_over_the_old_mission() -> None:
    ms, clock = arduplane_server()
    upload(ms, 5)  # home + old items 1..4
    old = xs(ms)
    assert old == [-353600001, -353600002, -353600003, -353600004] and ms.version == 1

    def new(seq: int) -> SimpleNamespace:
        return item_msg(seq, x=-350000000 - seq)

    # Cancelled: COUNT 4 truncates the store to 4, items 0 and 1 are written over theirs.
    ms.on_message(msg("MISSION_COUNT", count=4), GCS)
    ms.on_message(new(0), GCS)
    ms.on_message(new(1), GCS)
    # Meanwhile a legacy request reads the store as edited so far.
    assert ms.on_message(msg("MISSION_REQUEST", seq=1), GCS)[0].fields["x"] == -350000001 * 1e-7
    clock.t_s += 8.1
    assert names(ms.poll()) == [("mission_ack", Result.OPERATION_CANCELLED)]
    assert xs(ms) == [-350000001, -353600002, -353600003] and ms.version == 2
    # A bad item: the items before it stay written.
    ms.on_message(msg("MISSION_COUNT", count=6), GCS)
    ms.on_message(new(0), GCS)
    ms.on_message(new(1), GCS)
    ms.on_message(new(2), GCS)
    assert names(ms.on_message(item_msg(3, frame=11), GCS)) == [
        ("mission_ack", Result.UNSUPPORTED_FRAME)
    ]
    assert xs(ms) == [-350000001, -350000002, -353600003] and ms.version == 3
    # Restarted by the uploader's own COUNT: what the first attempt wrote is kept under it.
    ms.on_message(msg("MISSION_COUNT", count=3), GCS)
    ms.on_message(item_msg(0), GCS)
    ms.on_message(item_msg(1, x=-340000001), GCS)
    ms.on_message(msg("MISSION_COUNT", count=3), GCS)
    assert xs(ms) == [-340000001, -350000002] and ms.version == 4
    assert names(upload(ms, 3)) == [("mission_ack", Result.ACCEPTED)]
    assert xs(ms) == [-353600001, -353600002] and ms.version == 5


def test_the_px4_choice_keeps_the_old_mission_until_an_upload_completes() -> None:
    ms, clock = server()
    upload(ms, 4)
    before = ms.items
    ms.on_message(msg("MISSION_COUNT", count=2), GCS)
    ms.on_message(item_msg(0, x=-350000000), GCS)
    clock.t_s += 5.1
    assert names(ms.poll()) == [("mission_ack", Result.OPERATION_CANCELLED)]
    assert ms.items == before and ms.version == 1


def test_arduplane_past_the_end_and_unknown_mission_types() -> None:
    ms, _ = arduplane_server()
    upload(ms, 3)
    # get_item: MISSION_COUNT "to educate the GCS", then MISSION_ERROR.
    out = ms.on_message(msg("MISSION_REQUEST_INT", seq=3), GCS)
    assert [(o.name, o.fields.get("count", o.fields.get("type"))) for o in out] == [
        ("mission_count", 3),
        ("mission_ack", Result.ERROR),
    ]
    assert names(ms.on_message(msg("MISSION_REQUEST", seq=7), OTHER))[1] == (
        "mission_ack",
        Result.ERROR,
    )
    # Type 255 ("all") and any other without a protocol: UNSUPPORTED, item requests unanswered.
    for mtype in (3, 255):
        for kind in ("MISSION_REQUEST_LIST", "MISSION_COUNT", "MISSION_CLEAR_ALL"):
            (ack,) = ms.on_message(typed(kind, mtype, count=1), GCS)
            assert (ack.name, ack.fields["type"], ack.fields["mission_type"]) == (
                "mission_ack",
                Result.UNSUPPORTED,
                mtype,
            )
        assert ms.on_message(typed("MISSION_REQUEST_INT", mtype, seq=0), GCS) == []
        m = item_msg(0)
        m.mission_type = mtype
        assert names(ms.on_message(m, GCS)) == [("mission_ack", Result.UNSUPPORTED)]
    assert len(ms.items) == 3 and ms.version == 1  # CLEAR_ALL of type 255 cleared nothing
