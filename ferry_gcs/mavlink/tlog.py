"""Reading a ``.tlog`` back, through pymavlink like a live link.

``MavLink`` writes each packet as ``>Q`` µs since 1970 + the raw packet, with 3 in the low two
timestamp bits for packets it sent and 0 for packets it received; ``read_tlog`` returns that
direction with every record it knows (``messages.BY_NAME``), in file order. ``dump_tlog``
returns every packet, decoded with the ferry dialect (FERRY_* by name, not UNKNOWN_534xx), as
plain fields for ``ferry-gcs log``.
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import ferry_dialect
from ferry_gcs.mavlink.convert import from_pymavlink
from ferry_gcs.mavlink.messages import Message

__all__ = ["TlogPacket", "TlogRecord", "dump_tlog", "read_tlog"]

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


def read_tlog(
    path: str | Path, *, types: Iterable[type[Message]] | None = None
) -> Iterator[TlogRecord]:
    """The records in ``path`` (only of ``types`` when given); unknown packet types skipped."""
    wanted = None if types is None else tuple(types)
    for raw, time_s, sent in _packets(path):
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


def dump_tlog(path: str | Path, *, names: Iterable[str] | None = None) -> Iterator[TlogPacket]:
    """Every packet in ``path`` (only those named in ``names`` when given), in file order."""
    wanted = None if names is None else {n.upper() for n in names}
    for raw, time_s, sent in _packets(path):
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
