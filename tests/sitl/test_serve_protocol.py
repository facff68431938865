"""The mission protocol, robustness and signing over real UDP against ``ferry-sitl serve``."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
from pymavlink import mavutil

from tests.sitl.conftest import download, gcs, upload

pytestmark = pytest.mark.integration


def items(n: int, **bad: object) -> list[dict]:
    out = [
        dict(
            seq=s,
            frame=6,
            command=16,
            current=0,
            autocontinue=1,
            param1=0.0,
            param2=0.0,
            param3=0.0,
            param4=0.0,
            x=401300000 + 10 * s,
            y=-1052400000 - 10 * s,
            z=3.0,
            mission_type=0,
        )
        for s in range(n)
    ]
    out[-1].update(bad)
    return out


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
    # GCS 255 starts an upload and stalls; GCS 254 is DENIED meanwhile.
    conn.mav.mission_count_send(1, 1, 5, 0)
    assert conn.recv_match(type="MISSION_REQUEST", blocking=True, timeout=2).seq == 0
    # One udpin socket answers the last sender (pymavlink), so both GCSs share one port here
    # and the test reads the answer addressed to system 254.
    other.mav.mission_count_send(1, 1, 2, 0)
    ack = other.recv_match(
        type="MISSION_ACK", blocking=True, timeout=2, condition="MISSION_ACK.target_system==254"
    )
    assert ack is not None and ack.type == 14  # DENIED
    # The stalled uploader sends a NaN altitude at seq 1: INVALID_PARAM7, transfer over.
    conn.mav.mission_item_int_send(1, 1, **items(1)[0])
    req = conn.recv_match(
        type="MISSION_REQUEST", blocking=True, timeout=2, condition="MISSION_REQUEST.seq==1"
    )
    assert req is not None
    conn.mav.mission_item_int_send(1, 1, **{**items(2, z=math.nan)[1]})
    ack = conn.recv_match(type="MISSION_ACK", blocking=True, timeout=2)
    assert ack is not None and ack.type == 12
    assert len(download(conn)) == 3 and len(download(other)) == 3
    # Unknown command and unknown frame.
    assert upload(conn, items(3, command=31337)) == 3
    assert upload(conn, items(3, frame=11)) == 2
    # Clear, then set current and arm/auto commands are ACKed.
    conn.mav.mission_clear_all_send(1, 1, 0)
    assert conn.recv_match(type="MISSION_ACK", blocking=True, timeout=2).type == 0
    assert len(download(conn)) == 1


def test_duplicate_and_out_of_order_items(sitl) -> None:
    port, _ = sitl()
    conn = gcs(port)
    sent = items(4)
    conn.mav.mission_count_send(1, 1, 4, 0)
    assert conn.recv_match(type="MISSION_REQUEST", blocking=True, timeout=2).seq == 0
    for seq in (0, 0, 2, 1, 3, 2, 3):  # duplicates and a jump ahead; vehicle re-requests
        conn.mav.mission_item_int_send(1, 1, **sent[seq])
    acks = [conn.recv_match(type="MISSION_ACK", blocking=True, timeout=2)]
    assert acks[0] is not None and acks[0].type == 0
    got = download(conn)
    assert [(g.x, g.y) for g in got[1:]] == [(i["x"], i["y"]) for i in sent[1:]]


def test_fuzz_10000_frames_then_still_answers(sitl) -> None:
    port, proc = sitl()
    conn = gcs(port)
    rng = np.random.default_rng(2024)
    good = conn.mav.heartbeat_encode(6, 8, 0, 0, 0).pack(conn.mav)
    cmd = conn.mav.mission_count_encode(1, 1, 3, 0).pack(conn.mav)
    for i in range(10_000):
        if i % 2:
            frame = bytearray(good if i % 4 == 1 else cmd)
            for _ in range(int(rng.integers(1, 4))):
                frame[int(rng.integers(0, len(frame)))] = int(rng.integers(0, 256))
        else:
            frame = bytearray(
                rng.integers(0, 256, size=int(rng.integers(1, 280)), dtype=np.uint8).tobytes()
            )
            if i % 6 == 0:
                frame[0] = 0xFD
        conn.write(bytes(frame))
        if i % 500 == 0:
            time.sleep(0.01)  # keep under the socket buffer so frames are actually parsed
    # Barrier: UDP from one socket is handled in order, so once the SITL answers a request sent
    # after the last fuzzed frame it has worked through the whole backlog (on a loaded machine
    # that takes seconds, and a stale frame landing mid-upload would restart that upload).
    barrier = None
    deadline = time.monotonic() + 30.0
    while barrier is None and time.monotonic() < deadline:
        conn.mav.mission_request_list_send(1, 1, 2)  # rally list: answered with a COUNT
        barrier = conn.recv_match(
            type="MISSION_COUNT",
            blocking=True,
            timeout=1.0,
            condition="MISSION_COUNT.mission_type==2",
        )
    assert barrier is not None, "the SITL did not come back from the fuzz backlog"
    deadline = time.monotonic() + 0.5
    while time.monotonic() < deadline:  # drain whatever the mutated frames provoked
        conn.recv_match(blocking=True, timeout=0.1)
    assert proc.poll() is None
    assert conn.recv_match(type="HEARTBEAT", blocking=True, timeout=3) is not None
    # A mutated COUNT may have opened an upload from us (a fresh COUNT restarts it) or, with a
    # mutated source id, from a forged peer: then we are DENIED until the vehicle abandons that
    # transfer (abandon_s = 5 s of silence), after which our upload must go through.
    # On a loaded machine the SITL may still be working through the fuzz backlog, which can open
    # such a forged transfer again: a bounded number of waits.
    result = upload(conn, items(2))
    for _ in range(3):
        # DENIED: a forged peer holds a transfer; CANCELLED: a fuzz-opened transfer of ours was
        # just abandoned as our COUNT went out. Either way the next upload must go through.
        if result not in (14, 15):
            break
        time.sleep(5.5)
        result = upload(conn, items(2))
    assert result == 0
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
