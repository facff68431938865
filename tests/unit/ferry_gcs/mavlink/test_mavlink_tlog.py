"""read_tlog's framed fast path against pymavlink's parser, on hand-built tlogs.

The typed read frames records itself and decodes only the wanted message ids; it must give
exactly what pymavlink's byte-by-byte parser gives (same records, times, directions), skip a
packet with a bad CRC as the link would, drop a torn last record, and hand a file that does
not frame (garbage between records) to pymavlink whole.
"""

from __future__ import annotations

import struct
from pathlib import Path

import ferry_dialect

ferry_dialect.install()
from pymavlink.dialects.v20 import ferry  # noqa: E402

from ferry_gcs.mavlink import tlog  # noqa: E402
from ferry_gcs.mavlink.messages import GlobalPositionInt, Heartbeat, MissionCount  # noqa: E402

T0_US = 1_797_567_443_000_000


def _packet(msg, *, v1: bool = False, key: bytes | None = None) -> bytes:
    mav = ferry.MAVLink(None, srcSystem=1, srcComponent=1)
    if v1:
        mav.WIRE_PROTOCOL_VERSION = "1.0"
    if key is not None:
        mav.signing.secret_key = key
        mav.signing.sign_outgoing = True
    return bytes(msg.pack(mav, force_mavlink1=v1))


def _record(i: int, packet: bytes, *, sent: bool = False) -> bytes:
    return struct.pack(">Q", (T0_US + 1000 * i) & ~3 | (3 if sent else 0)) + packet


def _messages() -> list[bytes]:
    out = []
    for i in range(40):
        gpi = ferry.MAVLink_global_position_int_message(
            i, -274_000_000 + i, 1_530_000_000 - 3 * i, 30_000, 0, 0, 0, 0, 0
        )
        key = bytes(32) if i % 7 == 0 else None
        out.append(_record(3 * i, _packet(gpi, v1=i % 5 == 0, key=key)))
        hb = ferry.MAVLink_heartbeat_message(1, 3, 129, 10, 4, 3)
        out.append(_record(3 * i + 1, _packet(hb), sent=i % 2 == 1))
        count = ferry.MAVLink_mission_count_message(1, 1, i, 0)
        out.append(_record(3 * i + 2, _packet(count)))
    return out


def _slow(path: Path, types: tuple) -> list:
    """pymavlink's parser over the whole file, filtered afterwards."""
    return [
        r
        for r in (
            tlog.TlogRecord(time_s=t, sent=s, msg=m)
            for raw, t, s in tlog._packets(path)
            if raw.get_type() != "BAD_DATA"
            for m in [tlog.from_pymavlink(raw)]
            if m is not None
        )
        if isinstance(r.msg, types)
    ]


def test_typed_read_equals_pymavlink_parse(tmp_path: Path) -> None:
    path = tmp_path / "t.tlog"
    path.write_bytes(b"".join(_messages()))
    assert len(list(tlog._frames(path.read_bytes()) or [])) == 120  # the fast path, every record
    for types in [(GlobalPositionInt,), (Heartbeat, MissionCount)]:
        fast = list(tlog.read_tlog(path, types=types))
        assert fast == _slow(path, types)
    gpi = list(tlog.read_tlog(path, types=(GlobalPositionInt,)))
    assert len(gpi) == 40 and gpi[3].msg.lat == -274_000_000 + 3
    assert gpi[1].time_s == (T0_US + 3000) / 1e6
    hb = list(tlog.read_tlog(path, types=(Heartbeat,)))
    assert [r.sent for r in hb[:4]] == [False, True, False, True]


def test_bad_crc_is_skipped_and_torn_tail_dropped(tmp_path: Path) -> None:
    records = _messages()
    bad = bytearray(records[3])  # the second GLOBAL_POSITION_INT (lat -273999999)
    bad[-1] ^= 0xFF  # its CRC's high byte
    records[3] = bytes(bad)
    path = tmp_path / "t.tlog"
    path.write_bytes(b"".join(records) + records[0][:20])  # a torn copy of the first one
    fast = list(tlog.read_tlog(path, types=(GlobalPositionInt,)))
    assert [r.msg.lat for r in fast] == [-274_000_000 + i for i in range(40) if i != 1]
    assert fast == _slow(path, (GlobalPositionInt,))


def test_a_file_that_does_not_frame_goes_to_pymavlink(tmp_path: Path) -> None:
    records = _messages()
    path = tmp_path / "t.tlog"
    path.write_bytes(b"".join(records[:30]) + b"\x00garbage\x00" + b"".join(records[30:]))
    data = path.read_bytes()
    assert tlog._frames(data) is None
    fast = list(tlog.read_tlog(path, types=(GlobalPositionInt,)))
    assert fast == _slow(path, (GlobalPositionInt,))
    assert len(fast) >= 10  # the records before the garbage at least


def test_empty_file(tmp_path: Path) -> None:
    path = tmp_path / "t.tlog"
    path.write_bytes(b"")
    assert list(tlog.read_tlog(path, types=(GlobalPositionInt,))) == []
