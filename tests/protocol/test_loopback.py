"""VehicleClient over real UDP on 127.0.0.1 against a scripted pymavlink vehicle thread.

Upload + read-back, params (echo and refusal), a whole tour (start, follow, report), signing
and the tlog (read back with mavutil and with the mavlogdump.py script). Every wait is bounded.
"""

from __future__ import annotations

import json
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from ferry_gcs.errors import LinkError, LinkTimeout
from ferry_gcs.mavlink.codec import items_to_tour, tour_to_items
from ferry_gcs.mavlink.link import MavLink
from ferry_gcs.mavlink.machine import Timeouts
from ferry_gcs.mavlink.params import ParamRefused, as_real32
from ferry_gcs.mavlink.vehicle import VehicleClient
from protocol.loopback_vehicle import HOME_E7, LoopbackVehicle
from protocol.test_mission_upload import TOUR

pytestmark = pytest.mark.integration
KEY = bytes(range(32))
FAST = Timeouts(ack_s=0.3, item_s=0.1, max_retries=10)
"""Short timeouts keep the re-send tests quick; ten re-sends give a busy machine (the vehicle
thread shares this process) over 3 s of patience before a transaction fails."""


class Session:
    def __init__(
        self,
        tmp_path: Path,
        *,
        gcs_key: bytes | None = None,
        vehicle_key: bytes | None = None,
        **vehicle_kw: object,
    ) -> None:
        self.tlog = tmp_path / "traffic.tlog"
        self.link = MavLink("udpin:127.0.0.1:0", tlog_path=self.tlog, signing_key=gcs_key)
        port = self.link.local_address[1]
        self.vehicle = LoopbackVehicle(port, key=vehicle_key, **vehicle_kw)
        self.vehicle.start()
        self.client = VehicleClient(self.link, timeouts=FAST, transaction_timeout_s=10.0)

    def close(self) -> None:
        self.vehicle.stop()
        self.link.close()


@pytest.fixture
def session(tmp_path: Path) -> Iterator[Session]:
    s = Session(tmp_path)
    yield s
    s.close()


def test_lost_final_ack_is_settled_by_the_read_back(session: Session) -> None:
    # The vehicle took the mission but its ACK was lost; the re-sent last item is answered
    # ERROR (ArduPlane): the client reads the mission back, finds it taken, uploads once.
    session.client.wait_vehicle(5.0)
    items = tour_to_items(TOUR)
    session.vehicle.final_acks_lost = 1
    held = session.client.upload_mission(items, verify=False)
    assert len(held) == len(items) and session.vehicle.final_acks_lost == 0
    assert [m.seq for m in session.vehicle.stored] == list(range(len(items)))
    assert session.vehicle.seen.mission_counts == 1


def test_lost_upload_behind_a_lost_ack_is_uploaded_again(session: Session) -> None:
    # The vehicle dropped the upload at its last item (its timeout ended it): the re-sent item
    # gets ERROR, the read-back shows the old (empty) mission, so the client uploads again.
    session.client.wait_vehicle(5.0)
    items = tour_to_items(TOUR)
    session.vehicle.forget_upload_at_last_item = 1
    held = session.client.upload_mission(items)
    assert [(h.seq, h.command) for h in held] == [(i.seq, i.command) for i in items]
    assert session.vehicle.seen.mission_counts == 2


def test_upload_is_verified_by_read_back(session: Session) -> None:
    session.client.wait_vehicle(5.0)
    items = tour_to_items(TOUR)
    held = session.client.upload_mission(items)
    assert (held[0].x, held[0].y, held[0].frame) == (*HOME_E7, 0)  # vehicle's home at seq 0
    assert [(i.x, i.y) for i in held[1:]] == [(i.x, i.y) for i in items[1:]]
    back = items_to_tour(held, origin=TOUR.origin)
    assert back.loiter_radius_m == pytest.approx(2.865, abs=1e-6)  # REAL32 on the wire
    assert back.waypoints_m[2] == pytest.approx((30.0, 30.0), abs=0.01)
    session.client.clear_mission()
    assert session.client.download_mission() == ()


def test_driver_resends_after_the_timeout_on_a_real_link(session: Session) -> None:
    from ferry_gcs.mavlink.messages import MissionItemInt
    from ferry_gcs.mavlink.tlog import read_tlog

    session.client.wait_vehicle(5.0)
    session.vehicle.ignore_item_once = {2, 4}
    session.client.upload_mission(tour_to_items(TOUR), verify=False)
    assert [(i.x, i.y) for i in session.vehicle.stored] == [(i.x, i.y) for i in tour_to_items(TOUR)]
    session.link.close()
    sent = [r.msg.seq for r in read_tlog(session.tlog, types=(MissionItemInt,)) if r.sent]
    assert sent == [0, 1, 2, 2, 3, 4, 4, 5]  # each ignored item re-sent once, after ack_s


def test_params_are_confirmed_refused_and_tour_id_goes_last(session: Session) -> None:
    session.client.wait_vehicle(5.0)
    got = session.client.push_node_params(25, {"P_TARGET": 0.4, "RT_DB": -12.5})
    assert got == {"P_TARGET": as_real32(0.4), "RT_DB": -12.5}
    assert session.vehicle.node_params["P_TARGET"] == as_real32(0.4)
    with pytest.raises(
        ParamRefused,
        match=r"param P_TARGET on component 25: set 2, component "
        "kept 0.4",
    ):
        session.client.push_node_params(25, {"P_TARGET": 2.0})
    session.client.push_radio_params({"TOUR_ID": 7.0, "D_MAX_M": 120.0})
    radio_sets = [name for comp, name, _ in session.vehicle.seen.param_sets if comp == 191]
    assert radio_sets == ["D_MAX_M", "TOUR_ID"]


def test_a_whole_tour_start_follow_report(session: Session) -> None:
    client = session.client
    client.wait_vehicle(5.0)
    client.push_radio_params({"TOUR_ID": 3.0, "D_MAX_M": 120.0})
    client.upload_mission(tour_to_items(TOUR))
    assert client.start_tour() == "auto_arm"
    assert session.vehicle.seen.commands == [224, 176, 400]
    events: list = []
    progress = client.follow_tour(10.0, events.append, tour_id=3)
    assert progress.ended_by == "item_reached" and progress.last_seq == 5
    assert list(progress.reached) == [1, 2, 3, 4, 5]
    assert {type(e).__name__ for e in events} == {"MissionCurrent", "MissionItemReached"}
    report = client.fetch_report(3)
    assert (report.tour_id, report.length_m, report.failsafe, report.aborted) == (
        3,
        61.5,
        True,
        False,
    )
    assert report.nodes[0].energy_j == 4712.5 and report.nodes[0].eligibility == (-0.75, 0.125)
    client.link.recv(None, 0.2)
    assert session.vehicle.seen.report_acks[:1] == [3]


def test_report_of_an_unfinished_tour_times_out_saying_so(session: Session) -> None:
    session.client.wait_vehicle(5.0)
    with pytest.raises(LinkTimeout, match="report of tour 99: radio reports the tour unknown"):
        session.client.fetch_report(99)


def test_follow_tour_detects_heartbeat_loss(tmp_path: Path) -> None:
    # The scripted aircraft never flies: after the arm only silence follows.
    s = Session(tmp_path, heartbeat_until_arm_only=True, flies=False)
    try:
        s.client.heartbeat_loss_s = 0.6
        s.client.wait_vehicle(5.0)
        s.client.upload_mission(tour_to_items(TOUR), verify=False)
        s.client.start_tour()
        # The watchdog is far beyond the loss limit, so only the silence can end the follow
        # however slow this machine is; it must have waited out the limit by the clock.
        start_s = time.monotonic()
        with pytest.raises(LinkError, match=r"no HEARTBEAT from autopilot for 0.6 s"):
            s.client.follow_tour(120.0)
        assert time.monotonic() - start_s >= 0.6
    finally:
        s.close()


def test_signing_refuses_an_unsigned_vehicle(tmp_path: Path) -> None:
    s = Session(tmp_path, gcs_key=KEY)
    try:
        with pytest.raises(LinkTimeout, match="no HEARTBEAT from autopilot 1/1"):
            s.client.wait_vehicle(1.0)
    finally:
        s.close()


def test_signing_refuses_a_vehicle_with_another_key(tmp_path: Path) -> None:
    s = Session(tmp_path, gcs_key=KEY, vehicle_key=bytes(32 * [7]))
    try:
        with pytest.raises(LinkTimeout):
            s.client.wait_vehicle(1.0)
    finally:
        s.close()


def test_signed_session_works_both_ways(tmp_path: Path) -> None:
    s = Session(tmp_path, gcs_key=KEY, vehicle_key=KEY)
    try:
        s.client.wait_vehicle(5.0)
        # The vehicle holds the key too, so it verified our signed PARAM_SET before echoing.
        assert s.client.push_node_params(25, {"PHI": 2.0}) == {"PHI": 2.0}
    finally:
        s.close()
    raw = s.tlog.read_bytes()
    # MAVLink 2 with the signed flag (incompat 0x01) right after the 8-byte timestamp.
    assert raw[8] == 0xFD and raw[10] & 0x01


def _tlog_session(tmp_path: Path) -> Path:
    s = Session(tmp_path)
    try:
        s.client.wait_vehicle(5.0)
        s.client.upload_mission(tour_to_items(TOUR))
    finally:
        s.close()
    return s.tlog


def test_tlog_holds_both_directions_for_mavutil(tmp_path: Path) -> None:
    from pymavlink import mavutil

    tlog = _tlog_session(tmp_path)
    log = mavutil.mavlink_connection(str(tlog))
    seen: set[tuple[str, int]] = set()
    for _ in range(10_000):
        m = log.recv_match(blocking=False)
        if m is None:
            break
        seen.add((m.get_type(), m.get_srcSystem()))
    log.close()
    assert {
        ("HEARTBEAT", 255),
        ("HEARTBEAT", 1),
        ("MISSION_COUNT", 255),
        ("MISSION_ITEM_INT", 255),
        ("MISSION_REQUEST_INT", 1),
        ("MISSION_ACK", 1),
        ("MISSION_REQUEST_LIST", 255),
        ("MISSION_ITEM_INT", 1),
    } <= seen


def test_tlog_reads_with_the_mavlogdump_script(tmp_path: Path) -> None:
    tlog = _tlog_session(tmp_path)
    script = Path(sys.executable).parent / "mavlogdump.py"
    out = subprocess.run(
        [sys.executable, str(script), "--format", "json", "--show-source", str(tlog)],
        capture_output=True,
        text=True,
        timeout=60,
        check=True,
    )
    rows = [json.loads(line) for line in out.stdout.splitlines() if line.startswith("{")]
    kinds = {(r["meta"]["type"], r["meta"].get("srcSystem")) for r in rows}
    assert ("MISSION_COUNT", 255) in kinds and ("MISSION_REQUEST_INT", 1) in kinds


def test_read_tlog_gives_records_with_their_direction(tmp_path: Path) -> None:
    from ferry_gcs.mavlink.messages import MissionCount, MissionRequestInt
    from ferry_gcs.mavlink.tlog import read_tlog

    tlog = _tlog_session(tmp_path)
    records = list(read_tlog(tlog, types=(MissionCount, MissionRequestInt)))
    sent = [(type(r.msg).__name__, r.msg.src_system) for r in records if r.sent]
    got = [(type(r.msg).__name__, r.msg.src_system) for r in records if not r.sent]
    assert sent[0] == ("MissionCount", 255)
    # Upload: 6 requests from the vehicle; read-back: COUNT from the vehicle, 6 our requests.
    assert got.count(("MissionRequestInt", 1)) == 6 and ("MissionCount", 1) in got
    assert sent.count(("MissionRequestInt", 255)) == 6
    times = [r.time_s for r in records]
    assert times == sorted(times) and times[-1] - times[0] < 10.0
