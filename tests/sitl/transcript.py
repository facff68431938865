"""One scripted mission-protocol exchange, to hold the SITL and the real ArduPlane to one answer.

`mission_protocol_transcript` drives a vehicle that already holds ``OLD`` (home + 3 waypoints)
through the corners of ArduPlane 4.6.2's MissionItemProtocol that docs/SITL.md ("Mission
protocol") models: stray items during an upload, a legacy read of the store mid-upload, the
upload cancelled by its timeout, what the store then holds, a read past the mission's end and a
mission type without a protocol. It returns what the vehicle answered, as plain values, so
`tests/sitl/test_serve_protocol.py` checks ``ferry-sitl serve`` against `EXPECTED` and
`tests/arduplane/test_real_arduplane.py` checks the real firmware against the same `EXPECTED`.
"""

from __future__ import annotations

import time
from typing import Any

from tests.patience import answer_wait_s
from tests.sitl.conftest import download, items

OLD = items(4)
"""The mission the vehicle holds first: seq 0 (home on read-back) and 3 waypoints."""
NEW = [dict(it, x=it["x"] + 5000) for it in items(3)]
"""The upload left unfinished: each x 5000 × 1e-7° (≈ 56 m) north of OLD's."""

EXPECTED: dict[str, Any] = {
    # The duplicate of item 1 (taken) and of item 0: MISSION_ACK INVALID_SEQUENCE each.
    "stray_acks": [13, 13],
    # A legacy MISSION_REQUEST for item 1 mid-upload: answered from the store as written so far
    # (its float32 degrees hold ±4e-7°, so the nearer of the two uploads is what is recorded).
    "legacy_read": "new",
    # MISSION_REQUEST_INT mid-upload: DENIED.
    "int_read_ack": 14,
    # The upload's end, 8 s (ArduPlane time) after its last item: OPERATION_CANCELLED.
    "cancel_ack": 15,
    # What is stored then: truncated to the new count 3, items 0 and 1 written over the old.
    "stored_x": [NEW[1]["x"], OLD[2]["x"]],
    # Item 7 of 3: MISSION_COUNT (3), then MISSION_ERROR.
    "past_end": [("MISSION_COUNT", 3), ("MISSION_ACK", 1)],
    # MISSION_REQUEST_LIST of type 255: MISSION_ACK UNSUPPORTED, of type 255.
    "type_255": (3, 255),
}


def _next(conn: Any, kinds: list[str], wait_s: float, *, seq: int | None = None) -> Any:
    """The next message of ``kinds`` from the autopilot to us (of ``seq``, if given), or None.

    Re-sent item requests and answers to other peers are passed over."""
    deadline = time.monotonic() + wait_s
    while (left_s := deadline - time.monotonic()) > 0:
        msg = conn.recv_match(type=kinds, blocking=True, timeout=left_s)
        if msg is None:
            return None
        if msg.get_srcComponent() != 1 or msg.target_system not in (0, conn.mav.srcSystem):
            continue
        if seq is not None and getattr(msg, "seq", seq) != seq:
            continue
        return msg
    return None


def mission_protocol_transcript(conn: Any, *, upload_timeout_s: float) -> dict[str, Any]:
    """Drive the exchange (module docstring) on a vehicle holding `OLD`; its answers.

    ``upload_timeout_s`` bounds the wait for the vehicle to cancel the unfinished upload, in
    wall seconds (ArduPlane: 8 s of its clock, i.e. 8 s / its speed-up)."""
    wait_s = answer_wait_s(2.0)
    requests = ["MISSION_REQUEST", "MISSION_REQUEST_INT"]
    out: dict[str, Any] = {}
    conn.mav.mission_count_send(1, 1, 3, 0)
    for seq in (0, 1):
        assert _next(conn, requests, wait_s, seq=seq) is not None, f"item {seq} not requested"
        conn.mav.mission_item_int_send(1, 1, **NEW[seq])
    assert _next(conn, requests, wait_s, seq=2) is not None, "item 2 not requested"
    acks = []
    for seq in (1, 0):
        conn.mav.mission_item_int_send(1, 1, **NEW[seq])
        ack = _next(conn, ["MISSION_ACK"], wait_s)
        acks.append(None if ack is None else int(ack.type))
    out["stray_acks"] = acks
    conn.mav.mission_request_send(1, 1, 1, 0)
    item = _next(conn, ["MISSION_ITEM", "MISSION_ACK"], wait_s)
    if item is not None and item.get_type() == "MISSION_ITEM":
        x = item.x * 1e7
        out["legacy_read"] = "new" if abs(x - NEW[1]["x"]) < abs(x - OLD[1]["x"]) else "old"
    else:
        out["legacy_read"] = item
    conn.mav.mission_request_int_send(1, 1, 1, 0)
    ack = _next(conn, ["MISSION_ITEM_INT", "MISSION_ACK"], wait_s)
    out["int_read_ack"] = int(ack.type) if ack is not None and hasattr(ack, "type") else ack
    ack = _next(conn, ["MISSION_ACK"], answer_wait_s(upload_timeout_s + 2.0))
    out["cancel_ack"] = None if ack is None else int(ack.type)
    out["stored_x"] = [int(it.x) for it in download(conn)[1:]]
    conn.mav.mission_request_int_send(1, 1, 7, 0)
    past = []
    for _ in range(2):
        msg = _next(conn, ["MISSION_COUNT", "MISSION_ACK", "MISSION_ITEM_INT"], wait_s)
        if msg is None:
            break
        value = msg.count if msg.get_type() == "MISSION_COUNT" else getattr(msg, "type", None)
        past.append((msg.get_type(), value))
    out["past_end"] = past
    conn.mav.mission_request_list_send(1, 1, 255)
    ack = _next(conn, ["MISSION_ACK", "MISSION_COUNT"], wait_s)
    out["type_255"] = (
        (int(ack.type), int(ack.mission_type)) if ack is not None and hasattr(ack, "type") else ack
    )
    return out
