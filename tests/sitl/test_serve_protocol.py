"""The mission protocol, robustness and signing over real UDP against ``ferry-sitl serve``."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
from pymavlink import mavutil

from sitl_sim.vehicle.personality import ARDUPLANE
from tests.patience import answer_wait_s, patience_s
from tests.sitl.conftest import download, gcs, items, upload
from tests.sitl.fuzz import BARRIER_RESEND_S, SEED, AfterBurst, after_burst, burst, fuzz_frames
from tests.sitl.transcript import EXPECTED, OLD, mission_protocol_transcript

pytestmark = pytest.mark.integration


def test_upload_under_30_percent_loss_completes(sitl) -> None:
    port, _ = sitl("--loss", "0.3", "--seed", "5")
    conn = gcs(port)
    sent = items(6)
    assert upload(conn, sent, timeout_s=40.0) == 0
    got = download(conn, timeout_s=40.0)
    assert [(g.x, g.y) for g in got[1:]] == [(i["x"], i["y"]) for i in sent[1:]]


def test_second_uploader_denied_and_bad_item_keeps_old_mission(sitl) -> None:
    port, _ = sitl()
    conn = gcs(port)
    other = gcs(port, system=254)
    assert upload(conn, items(3)) == 0
    wait_s = answer_wait_s(2.0)  # for each answer below
    # GCS 255 starts an upload and stalls; GCS 254 is DENIED meanwhile.
    conn.mav.mission_count_send(1, 1, 5, 0)
    assert conn.recv_match(type="MISSION_REQUEST", blocking=True, timeout=wait_s).seq == 0
    # One udpin socket answers the last sender (pymavlink), so both GCSs share one port here
    # and the test reads the answer addressed to system 254.
    other.mav.mission_count_send(1, 1, 2, 0)
    ack = other.recv_match(
        type="MISSION_ACK",
        blocking=True,
        timeout=wait_s,
        condition="MISSION_ACK.target_system==254",
    )
    assert ack is not None and ack.type == 14  # DENIED
    # The stalled uploader sends a NaN altitude at seq 1: INVALID_PARAM7, transfer over.
    conn.mav.mission_item_int_send(1, 1, **items(1)[0])
    req = conn.recv_match(
        type="MISSION_REQUEST", blocking=True, timeout=wait_s, condition="MISSION_REQUEST.seq==1"
    )
    assert req is not None
    conn.mav.mission_item_int_send(1, 1, **{**items(2, z=math.nan)[1]})
    ack = conn.recv_match(type="MISSION_ACK", blocking=True, timeout=wait_s)
    assert ack is not None and ack.type == 12
    assert len(download(conn)) == 3 and len(download(other)) == 3
    # Unknown command and unknown frame.
    assert upload(conn, items(3, command=31337)) == 3
    assert upload(conn, items(3, frame=11)) == 2
    # Clear, then set current and arm/auto commands are ACKed.
    conn.mav.mission_clear_all_send(1, 1, 0)
    assert conn.recv_match(type="MISSION_ACK", blocking=True, timeout=wait_s).type == 0
    assert len(download(conn)) == 1


def test_duplicate_and_out_of_order_items(sitl) -> None:
    port, _ = sitl()
    conn = gcs(port)
    sent = items(4)
    wait_s = answer_wait_s(2.0)  # for each answer below
    conn.mav.mission_count_send(1, 1, 4, 0)
    assert conn.recv_match(type="MISSION_REQUEST", blocking=True, timeout=wait_s).seq == 0
    for seq in (0, 0, 2, 1, 3, 2, 3):  # duplicates and a jump ahead
        conn.mav.mission_item_int_send(1, 1, **sent[seq])
    # As ArduPlane 4.6.2: each stray item (the second 0, the early 2 and 3) is NACKed
    # INVALID_SEQUENCE (13) and the upload goes on; the in-sequence ones complete it.
    nacks = []
    for _ in range(8):
        ack = conn.recv_match(type="MISSION_ACK", blocking=True, timeout=wait_s)
        assert ack is not None, f"no final ACK after NACKs {nacks}"
        if ack.type == 0:
            break
        nacks.append(ack.type)
    assert ack.type == 0 and nacks == [13, 13, 13]
    got = download(conn)
    assert [(g.x, g.y) for g in got[1:]] == [(i["x"], i["y"]) for i in sent[1:]]


def test_the_mission_protocol_transcript_is_arduplanes(sitl) -> None:
    # The same exchange against the real ArduPlane 4.6.2: tests/arduplane (opt-in).
    port, _ = sitl()
    conn = gcs(port)
    assert upload(conn, OLD) == 0
    got = mission_protocol_transcript(conn, upload_timeout_s=ARDUPLANE.upload_timeout_s)
    assert got == EXPECTED


def test_fuzz_burst_then_the_next_download_is_answered_at_once(sitl) -> None:
    # An intact COUNT of ours inside the burst opens an upload that nobody finishes. As
    # ArduPlane 4.6.2, the vehicle answers the next list request at once, but DENIED while that
    # upload is open: the mission comes back once the upload timeout (8 s after its last
    # item) has dropped it.
    port, proc = sitl()
    conn = gcs(port)
    assert upload(conn, items(3)) == 0
    # The yardstick, on this machine now: the same barrier + download after a burst of as many
    # harmless frames (HEARTBEATs), and plain downloads; the slowest of them.
    n = 20_000
    heartbeat = conn.mav.heartbeat_encode(6, 8, 0, 0, 0).pack(conn.mav)
    burst(conn, (heartbeat for _ in range(n)))
    benign = after_burst(conn, timeout_s=60.0, cut_frame=True)
    assert benign.first.get_type() == "MISSION_COUNT" and benign.stale_requests == 0
    plain_s = []
    for _ in range(4):
        t0 = time.monotonic()
        download(conn)
        plain_s.append(time.monotonic() - t0)

    # Two parts, each against its own yardstick. Working through the burst: a barrier sent into
    # a socket buffer that the burst filled is lost whatever the vehicle, and is sent again
    # only every BARRIER_RESEND_S, so that wait is quantised (0.507 s against 10 x 0.02 s failed
    # under load once); up to two lost barriers are the socket's, not the vehicle's. Then the
    # download itself, after the vehicle has caught up: that is what must come at once.
    def download_s(a: AfterBurst) -> float:
        return a.total_s - a.backlog_s

    yard_s = max(download_s(benign), *plain_s)
    bound_s = patience_s(yard_s)
    backlog_bound_s = patience_s(benign.backlog_s, plus_s=2 * BARRIER_RESEND_S)
    # The download waits out the open upload: the vehicle's own timeout runs by the wall clock
    # from its last progress, which came no later than the barrier's answer; then the next of
    # the download's list requests (re-sent every 0.25 s) is answered.
    mission_bound_s = patience_s(yard_s, plus_s=ARDUPLANE.upload_timeout_s + 0.25)
    burst(conn, fuzz_frames(conn.mav, n, np.random.default_rng(SEED)))
    fuzzed = after_burst(
        conn, timeout_s=max(60.0, 2 * (mission_bound_s + backlog_bound_s)), cut_frame=True
    )
    first = fuzzed.first
    assert proc.poll() is None
    # The burst did open an upload of ours (the vehicle asked us for its items); the one list
    # request is answered at once: DENIED while that upload is open, its OPERATION_CANCELLED
    # if it timed out just then, or the count once it is gone.
    assert fuzzed.stale_requests > 0
    assert first is not None, "the one list request after the burst was not answered"
    answer = (first.get_type(), first.count if first.get_type() == "MISSION_COUNT" else first.type)
    assert answer in {("MISSION_COUNT", 3), ("MISSION_ACK", 14), ("MISSION_ACK", 15)}, answer
    assert fuzzed.first_s <= bound_s, f"answered in {fuzzed.first_s:.3f} s vs {bound_s:.3f} s"
    fuzz_s = download_s(fuzzed)
    assert fuzz_s <= mission_bound_s, (
        f"mission back {fuzz_s:.3f} s after the fuzz vs {mission_bound_s:.3f} s allowed"
    )
    assert fuzzed.backlog_s <= backlog_bound_s, (
        f"{fuzzed.backlog_s:.3f} s to work through the fuzz vs {backlog_bound_s:.3f} s allowed"
    )
    # Nothing half open is left behind: HEARTBEAT, a new upload at the first try, its download.
    assert conn.recv_match(type="HEARTBEAT", blocking=True, timeout=max(3.0, bound_s)) is not None
    assert upload(conn, items(2)) == 0
    assert len(download(conn)) == 2


def test_signing_refuses_unsigned_upload_and_accepts_signed(sitl, tmp_path) -> None:
    key = bytes(range(32))
    key_file = tmp_path / "key.hex"
    key_file.write_text(key.hex() + "\n")
    port, _ = sitl("--signing-key-file", str(key_file))
    conn = mavutil.mavlink_connection(
        f"udpout:127.0.0.1:{port}", dialect="ferry", source_system=255, source_component=190
    )
    conn.mav.mission_count_send(1, 1, 2, 0)
    assert (
        conn.recv_match(type=["MISSION_REQUEST", "MISSION_ACK"], blocking=True, timeout=1.5) is None
    )
    conn.setup_signing(key, sign_outgoing=True)
    hb = None
    for _ in range(10):
        conn.mav.heartbeat_send(6, 8, 0, 0, 0)
        hb = conn.recv_match(type="HEARTBEAT", blocking=True, timeout=0.5)
        if hb is not None:
            break
    assert hb is not None and hb.get_signed()
    assert upload(conn, items(2)) == 0
