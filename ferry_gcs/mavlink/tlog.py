"""Reading a ``.tlog`` back, through pymavlink like a live link.

``MavLink`` writes each packet as ``>Q`` µs since 1970 + the raw packet, with 3 in the low two
timestamp bits for packets it sent and 0 for packets it received; ``read_tlog`` returns that
direction with every record it knows (``messages.BY_NAME``), in file order. ``dump_tlog``
returns every packet, decoded with the ferry dialect (FERRY_* by name, not UNKNOWN_534xx), as
plain fields for ``ferry-gcs log``.

``read_tlog(types=…)`` frames the records itself (timestamp, magic, length) and hands pymavlink
only the packets of the wanted message ids, decoded one by one (CRC checked as on the link):
pymavlink's byte-by-byte parser costs ≈ 0.3 ms a packet, so a real ArduPlane tour's 6 MB tlog
(136 k packets, a quarter of them GLOBAL_POSITION_INT) took 40 s to read for the trajectory
plot. A file whose records do not frame (not written by ``MavLink``) is read by pymavlink whole.
"""

from __future__ import annotations

import mmap
import os
import struct
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import ferry_dialect
from ferry_gcs.mavlink.convert import from_pymavlink
from ferry_gcs.mavlink.messages import Message

__all__ = ["TlogPacket", "TlogRecord", "dump_tlog", "read_tlog", "unknown_names"]

_SENT_LINK_BITS = 3
_MAX_RECORDS = 50_000_000
"""Bound on the read loop (a 1 GiB tlog holds far fewer packets)."""


@dataclass(frozen=True, slots=True, kw_only=True)
class TlogRecord:
    """One logged packet."""

    time_s: float
    """Unix time of the record [s] (µs resolution, low bits masked)."""
    sent: bool
    """True for packets the ground station sent, False for received ones."""
    msg: Message


def _packets(path: str | Path) -> Iterator[tuple[Any, float, bool]]:
    """(pymavlink message, unix time [s], sent) of every packet in ``path``, in file order."""
    from pymavlink import mavutil

    os.environ.setdefault("MAVLINK20", "1")
    ferry_dialect.install()
    log = mavutil.mavlink_connection(str(path), dialect=ferry_dialect.DIALECT)
    try:
        for _ in range(_MAX_RECORDS):
            raw = log.recv_match(blocking=False)
            if raw is None:
                return
            usec = round(raw._timestamp * 1e6)
            yield raw, (usec & ~3) / 1e6, getattr(raw, "_link", 0) == _SENT_LINK_BITS
    finally:
        log.close()


_STAMP = struct.Struct(">Q")
_V1_MAGIC, _V2_MAGIC = 0xFE, 0xFD
_V2_SIGNED = 0x01
"""incompat_flags bit: a 13-byte signature follows the CRC."""


def _frames(data: bytes | mmap.mmap) -> list[tuple[int, int, int]] | None:
    """(offset of the packet, its length, its message id) of every whole record, or None.

    None when a record does not start with a MAVLink magic byte: the file is not one packet
    per record, so only pymavlink's parser reads it right. A torn last record is dropped, as
    pymavlink drops it.
    """
    frames: list[tuple[int, int, int]] = []
    pos, end = 0, len(data)
    while pos + _STAMP.size + 1 <= end:
        start = pos + _STAMP.size
        magic = data[start]
        if magic == _V2_MAGIC and start + 10 <= end:
            signed = data[start + 2] & _V2_SIGNED
            length = 10 + data[start + 1] + 2 + (13 if signed else 0)
            msg_id = data[start + 7] | data[start + 8] << 8 | data[start + 9] << 16
        elif magic == _V1_MAGIC and start + 6 <= end:
            length = 6 + data[start + 1] + 2
            msg_id = data[start + 5]
        elif magic in (_V1_MAGIC, _V2_MAGIC):
            break  # torn header at the end
        else:
            return None
        if start + length > end:
            break  # torn packet at the end
        frames.append((start, length, msg_id))
        pos = start + length
    return frames


def _wanted_packets(
    path: str | Path, names: tuple[str, ...]
) -> Iterator[tuple[Any, float, bool]] | None:
    """As ``_packets``, only of the message ``names``; None when the file does not frame."""
    ferry_dialect.install()
    from pymavlink.dialects.v20 import ferry

    ids = {getattr(ferry, f"MAVLINK_MSG_ID_{n}") for n in names}
    decoder = ferry.MAVLink(None)
    with open(path, "rb") as f:
        size = os.fstat(f.fileno()).st_size
        data: bytes | mmap.mmap = mmap.mmap(f.fileno(), 0, access=mmap.ACCESS_READ) if size else b""
    frames = _frames(data)
    if frames is None:
        return None

    def packets() -> Iterator[tuple[Any, float, bool]]:
        for start, length, msg_id in frames:
            if msg_id not in ids:
                continue
            try:
                raw = decoder.decode(bytearray(data[start : start + length]))
            except (ferry.MAVError, struct.error, ValueError):
                continue  # bad CRC or length: the link skips such a packet too
            (usec,) = _STAMP.unpack_from(data, start - _STAMP.size)
            yield raw, (usec & ~3) / 1e6, usec & 3 == _SENT_LINK_BITS

    return packets()


def read_tlog(
    path: str | Path, *, types: Iterable[type[Message]] | None = None
) -> Iterator[TlogRecord]:
    """The records in ``path`` (only of ``types`` when given); unknown packet types skipped."""
    wanted = None if types is None else tuple(types)
    packets = None if wanted is None else _wanted_packets(path, tuple(t.NAME for t in wanted))
    for raw, time_s, sent in _packets(path) if packets is None else packets:
        msg = from_pymavlink(raw) if raw.get_type() != "BAD_DATA" else None
        if msg is None or (wanted is not None and not isinstance(msg, wanted)):
            continue
        yield TlogRecord(time_s=time_s, sent=sent, msg=msg)


@dataclass(frozen=True, slots=True, kw_only=True)
class TlogPacket:
    """One logged packet as plain values (any message type the dialect knows)."""

    time_s: float
    sent: bool
    name: str
    """The message name (``FERRY_TOUR_SUMMARY``; ``BAD_DATA`` for bytes that did not parse)."""
    src_system: int
    src_component: int
    fields: dict[str, object]


def unknown_names(names: Iterable[str]) -> list[str]:
    """The ``names`` (any case) that are neither a message of the ferry dialect (common.xml +
    ferry.xml) nor ``BAD_DATA``, upper-cased and sorted."""
    ferry_dialect.install()
    from pymavlink.dialects.v20 import ferry

    known = {cls.msgname for cls in ferry.mavlink_map.values()} | {"BAD_DATA"}
    return sorted({n.upper() for n in names} - known)


def dump_tlog(path: str | Path, *, names: Iterable[str] | None = None) -> Iterator[TlogPacket]:
    """Every packet in ``path`` (only those named in ``names`` when given), in file order.

    ``names`` are message names or ``BAD_DATA``; ``ValueError`` names one that is neither
    (`unknown_names`).
    """
    wanted = None if names is None else {n.upper() for n in names}
    packets = None
    if wanted is not None:
        unknown = unknown_names(wanted)
        if unknown:
            raise ValueError(f"unknown message name(s) {', '.join(unknown)}")
        if "BAD_DATA" not in wanted:  # bytes that did not parse come only from the full parse
            packets = _wanted_packets(path, tuple(sorted(wanted)))
    for raw, time_s, sent in _packets(path) if packets is None else packets:
        name = raw.get_type()
        if wanted is not None and name not in wanted:
            continue
        fields = {k: v for k, v in raw.to_dict().items() if k != "mavpackettype"}
        yield TlogPacket(
            time_s=time_s,
            sent=sent,
            name=name,
            src_system=int(raw.get_srcSystem()),
            src_component=int(raw.get_srcComponent()),
            fields=fields,
        )
