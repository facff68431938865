"""``ferry-gcs demo``: the bundled SITL, missions/single_node, the transfer metapolicy, 40 tours."""

from __future__ import annotations

import argparse
import shutil
import sys
from pathlib import Path

from ferry_gcs.commands.run import add_forward, execute
from ferry_gcs.daemon.session import RunOptions
from ferry_gcs.errors import ConfigError

HELP = "fly 40 learning tours (transfer metapolicy) against the bundled SITL into runs/demo/"

MISSIONS = Path(__file__).resolve().parents[2] / "missions"
DEMO_TRIALS = 40
DEMO_SEED = 1


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", type=Path, default=Path("runs/demo"),
                        help="run folder, emptied first (default: runs/demo)")
    parser.add_argument("--trials", type=int, default=DEMO_TRIALS, help=argparse.SUPPRESS)
    add_forward(parser)
    parser.add_argument("--quiet", action="store_true", help="no per-tour lines or progress bar")


def main(args: argparse.Namespace) -> int:
    mission = MISSIONS / "single_node" / "mission.yaml"
    if not mission.exists():
        raise ConfigError(f"{mission}: missing: the demo needs the shipped single_node mission")
    # "Fresh each time": only a folder that is a demo run folder (or empty) is removed.
    if args.out.exists():
        if any(args.out.iterdir()) and not (args.out / "seeds.json").exists():
            raise ConfigError(f"{args.out}: exists and is not a run folder; not removing it")
        shutil.rmtree(args.out)
    opts = RunOptions(mission_path=mission, out=args.out, algorithm="transfer",
                      trials=args.trials, seed=DEMO_SEED, forward=args.forward,
                      forward_read_only=args.forward_read_only,
                      command=("ferry-gcs", *sys.argv[1:]))
    execute(opts, quiet=args.quiet)
    return 0
