"""``ferry-gcs log RUN_DIR``: a run's MAVLink traffic, ferry dialect decoded (FERRY_* by name).

Stock ``mavlogdump.py`` does not know the ferry dialect and prints its messages as
UNKNOWN_534xx; this reads the tlog through the dialect. One line per packet: UTC time, ``>``
sent by the ground station or ``<`` received, source system/component, name, fields.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from datetime import UTC, datetime
from pathlib import Path

from ferry_gcs.daemon.store import TLOG
from ferry_gcs.errors import ConfigError
from ferry_gcs.mavlink.tlog import TlogPacket, dump_tlog, unknown_names

__all__ = ["HELP", "add_arguments", "format_packet", "main"]

HELP = "print a run's MAVLink traffic (traffic.tlog) with the ferry dialect decoded"
LINKS = {"autopilot": TLOG, "field": "traffic-field.tlog"}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Flags of ``ferry-gcs log``."""
    parser.add_argument("run_dir", type=Path, help="run folder of `ferry-gcs run` (or a .tlog)")
    parser.add_argument(
        "--link",
        choices=tuple(LINKS),
        default="autopilot",
        help="which link's log: autopilot (traffic.tlog, default) or field "
        "(traffic-field.tlog of a --field-connect run)",
    )
    parser.add_argument(
        "--types",
        metavar="NAME,NAME",
        help="only these messages, e.g. FERRY_TOUR_SUMMARY,FERRY_TOUR_NODE",
    )
    parser.add_argument("--json", action="store_true", help="one JSON object per line")


def _value(v: object) -> object:
    if isinstance(v, float) and not math.isfinite(v):
        return str(v)
    if isinstance(v, bytes | bytearray):
        return v.hex()
    return v


def format_packet(p: TlogPacket, *, as_json: bool = False) -> str:
    """One packet as a line (text or JSON)."""
    when = datetime.fromtimestamp(p.time_s, tz=UTC).isoformat(timespec="microseconds")
    if as_json:
        return json.dumps(
            {
                "time": when,
                "sent": p.sent,
                "src": [p.src_system, p.src_component],
                "type": p.name,
                **{k: _value(v) for k, v in p.fields.items()},
            }
        )
    body = ", ".join(
        f"{k}={_value(v)!r}" if isinstance(v, str) else f"{k}={_value(v)}"
        for k, v in p.fields.items()
    )
    return f"{when} {'>' if p.sent else '<'} {p.src_system}/{p.src_component} {p.name} {{{body}}}"


def main(args: argparse.Namespace) -> int:
    """Print the packets; exit 2 when there is no tlog."""
    path = args.run_dir if args.run_dir.is_file() else args.run_dir / LINKS[args.link]
    if not path.is_file():
        raise ConfigError(f"{path}: missing: no {args.link} traffic logged in {args.run_dir}")
    names = [n.strip() for n in args.types.split(",") if n.strip()] if args.types else None
    if names is not None:
        unknown = unknown_names(names)
        if unknown:
            raise ConfigError(
                f"--types: {', '.join(unknown)}: not a message of the ferry dialect "
                "(MAVLink names such as HEARTBEAT, MISSION_ITEM_INT, FERRY_TOUR_SUMMARY)"
            )
    try:
        for packet in dump_tlog(path, names=names):
            print(format_packet(packet, as_json=args.json))
    except BrokenPipeError:  # `ferry-gcs log RUN | head`
        sys.stderr.close()
    return 0
