"""``ferry-sitl serve``: the simulated aircraft, ferry radio and sensor nodes on one MAVLink
link."""

from __future__ import annotations

import argparse
import signal
import sys
from pathlib import Path
from types import FrameType

import numpy as np

from sitl_sim import SimInputError
from sitl_sim.vehicle.autopilot import Boot
from sitl_sim.vehicle.geo import Origin
from sitl_sim.vehicle.link import DEFAULT_BAUD, Link, read_signing_key
from sitl_sim.vehicle.personality import PERSONALITIES
from sitl_sim.vehicle.server import Vehicle, run
from sitl_sim.worldfile import load_world

__all__ = ["HELP", "add_arguments", "main", "parse_speedup"]

HELP = "serve a world over MAVLink: ArduPlane-like (or PX4) autopilot, ferry radio, sensor nodes"


def add_baud(parser: argparse.ArgumentParser) -> None:
    """``--baud N``: serial line rate of the links (shared by serve and field)."""
    parser.add_argument(
        "--baud",
        type=int,
        default=DEFAULT_BAUD,
        metavar="N",
        help=f"serial line rate for /dev/tty* links [bit/s] (default "
        f"{DEFAULT_BAUD}, the telemetry-radio rate; UDP/TCP ignore it)",
    )


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Flags of ``ferry-sitl serve``."""
    parser.add_argument("world", type=Path, help="world file (world.yaml)")
    parser.add_argument(
        "--link",
        default="udpout:127.0.0.1:14550",
        help="pymavlink connection string (udpin:, udpout:, tcp:, tcpin:, serial)",
    )
    parser.add_argument("--speedup", default="1", help="X times real time, or 'max' (lock-step)")
    parser.add_argument("--seed", type=int, default=0, help="SITL seed (tour draws, packet loss)")
    parser.add_argument(
        "--no-field",
        action="store_true",
        help="autopilot only: loiters wait for an external release",
    )
    parser.add_argument(
        "--signing-key-file",
        type=Path,
        help="file with 64 hex chars: MAVLink 2 signing on, unsigned refused",
    )
    parser.add_argument(
        "--loss",
        type=float,
        default=0.0,
        help="share of incoming and outgoing packets dropped (seeded)",
    )
    parser.add_argument(
        "--autopilot",
        choices=sorted(PERSONALITIES),
        default="ardupilot",
        help="wire personality: ardupilot (home at seq 0, ArduPlane modes) or "
        "px4 (mission from seq 0, PX4 custom modes)",
    )
    boot = parser.add_argument_group("boot like a real ArduPlane 4.6.2 (docs/SITL.md; default off)")
    boot.add_argument(
        "--prearm-delay",
        type=float,
        default=0.0,
        metavar="S",
        help="refuse ARM (pre-arm checks failing) for S wall seconds after start",
    )
    boot.add_argument(
        "--count-refused",
        type=float,
        default=0.0,
        metavar="S",
        help="answer MISSION_COUNT with NO_SPACE for S wall seconds after start",
    )
    boot.add_argument(
        "--on-ground",
        action="store_true",
        help="start on the ground: only a NAV_TAKEOFF flown in AUTO gets airborne",
    )
    boot.add_argument(
        "--loiter-widen",
        type=float,
        default=1.0,
        metavar="F",
        help="with --no-field: fly loiter circles at F x their radius "
        "(ArduPlane 4.6.2 flew 51 m on 75.7 m: 1.47)",
    )
    add_baud(parser)


def parse_speedup(text: str) -> float | None:
    """``max`` -> None (lock-step); else a positive float; raises SimInputError."""
    if text == "max":
        return None
    try:
        value = float(text)
    except ValueError:
        value = -1.0
    if not 0.0 < value < float("inf"):
        raise SimInputError(f"--speedup: expected a positive number or 'max', got {text!r}")
    return value


def signing_key(path: Path | None) -> bytes | None:
    """The key in ``path`` (64 hex chars), or None; raises SimInputError."""
    if path is None:
        return None
    try:
        return read_signing_key(path.read_text())
    except (OSError, ValueError) as exc:
        raise SimInputError(f"{path}: signing key: {exc}") from exc


def check_common(args: argparse.Namespace) -> None:
    """Flag checks shared by serve and field."""
    if args.seed < 0:
        raise SimInputError(f"--seed: must be >= 0, got {args.seed}")
    if not 0.0 <= args.loss < 1.0:
        raise SimInputError(f"--loss: must be in [0, 1), got {args.loss}")
    if args.baud <= 0:
        raise SimInputError(f"--baud: must be a positive rate, got {args.baud}")


STOP_GRACE_S = 5.0
"""After SIGINT/SIGTERM the loop has this long to end by itself [s wall]."""


def install_stop() -> list[bool]:
    """SIGINT/SIGTERM set the returned flag, so the loop ends cleanly (exit 0).

    A loop that does not come back to its flag within ``STOP_GRACE_S`` is interrupted
    (KeyboardInterrupt, exit 130): pymavlink retries a lost TCP link inside its receive call,
    so a field whose autopilot went away (ArduPlane's SITL exits with its parent) would
    otherwise ignore the signal for ever.
    """
    flag = [False]

    def _stop(signum: int, frame: FrameType | None) -> None:
        flag[0] = True
        signal.setitimer(signal.ITIMER_REAL, STOP_GRACE_S)

    def _late(signum: int, frame: FrameType | None) -> None:
        raise KeyboardInterrupt

    signal.signal(signal.SIGALRM, _late)
    signal.signal(signal.SIGINT, _stop)
    signal.signal(signal.SIGTERM, _stop)
    return flag


def stopped() -> None:
    """The loop ended by itself: no interrupt after the grace time (call before cleaning up)."""
    signal.setitimer(signal.ITIMER_REAL, 0.0)


def boot_of(args: argparse.Namespace) -> Boot:
    """``--prearm-delay``, ``--count-refused``, ``--on-ground``, ``--loiter-widen``; raises
    SimInputError."""
    for name in ("prearm_delay", "count_refused"):
        value = getattr(args, name)
        if not 0.0 <= value < float("inf"):
            raise SimInputError(f"--{name.replace('_', '-')}: must be >= 0 s, got {value}")
    if not 1.0 <= args.loiter_widen < 10.0:
        raise SimInputError(f"--loiter-widen: must be in [1, 10), got {args.loiter_widen}")
    return Boot(
        prearm_delay_s=args.prearm_delay,
        count_refused_s=args.count_refused,
        on_ground=args.on_ground,
        loiter_widen=args.loiter_widen,
    )


def main(args: argparse.Namespace) -> int:
    """Load the world, open the link, serve until a signal."""
    check_common(args)
    boot = boot_of(args)
    speedup = parse_speedup(args.speedup)
    key = signing_key(args.signing_key_file)
    loaded = load_world(args.world)
    o = loaded.origin
    origin = Origin(lat_deg=o.lat_deg, lon_deg=o.lon_deg, alt_m=o.alt_m)
    vehicle = Vehicle(
        loaded.world,
        origin,
        seed=args.seed,
        field_on=not args.no_field,
        personality=PERSONALITIES[args.autopilot],
        boot=boot,
    )
    stop = install_stop()
    try:
        link = Link(
            args.link,
            components=vehicle.components,
            loss=args.loss,
            signing_key=key,
            rng=np.random.default_rng([args.seed, 0x1055]),
            baud=args.baud,
        )
    except OSError as exc:
        raise SimInputError(f"--link: {args.link}: {exc}") from exc
    print(f"ferry-sitl serve: listening on {args.link}", file=sys.stderr, flush=True)
    try:
        run(vehicle, link, speedup=speedup, stop=lambda: stop[0])
        stopped()
    finally:
        link.close()
    return 0
