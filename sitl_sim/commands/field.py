"""``ferry-sitl field``: the ferry radio and sensor nodes alone, following an external autopilot."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

from sitl_sim import SimInputError
from sitl_sim.commands.serve import (
    add_baud,
    check_common,
    install_stop,
    signing_key,
    stopped,
)
from sitl_sim.vehicle.companion import FieldCompanion
from sitl_sim.vehicle.fieldserver import run_field
from sitl_sim.vehicle.geo import Origin
from sitl_sim.vehicle.link import Link
from sitl_sim.worldfile import load_world

__all__ = ["HELP", "add_arguments", "main"]

HELP = (
    "ferry radio and sensor nodes for an external autopilot (ArduPlane, PX4 or "
    "serve --no-field): follows its telemetry, releases its loiters"
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Flags of ``ferry-sitl field``."""
    parser.add_argument("world", type=Path, help="world file (world.yaml)")
    parser.add_argument(
        "--autopilot",
        required=True,
        metavar="URL",
        help="pymavlink connection string of the autopilot (system 1, comp 1)",
    )
    parser.add_argument(
        "--link",
        default="udpout:127.0.0.1:14550",
        help="pymavlink connection string toward the GCS (radio and nodes)",
    )
    parser.add_argument("--seed", type=int, default=0, help="SITL seed (tour draws)")
    parser.add_argument(
        "--signing-key-file",
        type=Path,
        help="file with 64 hex chars: MAVLink 2 signing on both links",
    )
    parser.add_argument(
        "--loss", type=float, default=0.0, help="share of packets dropped on the GCS link (seeded)"
    )
    add_baud(parser)


def _open(
    url: str,
    components: list[int],
    *,
    flag: str,
    rng: np.random.Generator,
    loss: float,
    key: bytes | None,
    baud: int,
) -> Link:
    try:
        return Link(url, components=components, loss=loss, signing_key=key, rng=rng, baud=baud)
    except OSError as exc:
        raise SimInputError(f"{flag}: {url}: {exc}") from exc


def main(args: argparse.Namespace) -> int:
    """Load the world, open both links, follow the autopilot until a signal."""
    check_common(args)
    key = signing_key(args.signing_key_file)
    loaded = load_world(args.world)
    o = loaded.origin
    origin = Origin(lat_deg=o.lat_deg, lon_deg=o.lon_deg, alt_m=o.alt_m)
    companion = FieldCompanion(loaded.world, origin, seed=args.seed, clock=time.monotonic)
    stop = install_stop()
    autopilot = _open(
        args.autopilot,
        [companion.components[0]],
        flag="--autopilot",
        rng=np.random.default_rng([args.seed, 0xA9]),
        loss=0.0,
        key=key,
        baud=args.baud,
    )
    try:
        gcs = _open(
            args.link,
            companion.components,
            flag="--link",
            rng=np.random.default_rng([args.seed, 0x1055]),
            loss=args.loss,
            key=key,
            baud=args.baud,
        )
    except SimInputError:
        autopilot.close()
        raise
    print(
        f"ferry-sitl field: autopilot {args.autopilot}, listening on {args.link}",
        file=sys.stderr,
        flush=True,
    )
    try:
        run_field(companion, autopilot, gcs, stop=lambda: stop[0])
        stopped()
    finally:
        autopilot.close()
        gcs.close()
    return 0
