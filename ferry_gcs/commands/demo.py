"""``ferry-gcs demo``: the bundled SITL, missions/single_node, the transfer metapolicy, 40 tours."""

from __future__ import annotations

import argparse
import shutil
import sys
from pathlib import Path

from ferry_gcs.commands.run import add_forward, execute
from ferry_gcs.daemon.session import RunOptions, RunOutcome, run_session
from ferry_gcs.errors import ConfigError

HELP = (
    "fly 40 learning tours (transfer metapolicy) against the bundled SITL into runs/demo/, "
    "then 5 tours of the learned mean policy (exploit) into runs/demo/exploit/"
)

MISSIONS = Path(__file__).resolve().parents[2] / "missions"
DEMO_TRIALS = 40
DEMO_SEED = 1
DEMO_EXPLOIT_TOURS = 5


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--out",
        type=Path,
        default=Path("runs/demo"),
        help="run folder, emptied first (default: runs/demo)",
    )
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
    opts = RunOptions(
        mission_path=mission,
        out=args.out,
        algorithm="transfer",
        trials=args.trials,
        seed=DEMO_SEED,
        forward=args.forward,
        forward_read_only=args.forward_read_only,
        command=("ferry-gcs", *sys.argv[1:]),
    )
    execute(opts, quiet=args.quiet)
    # Exploit mode (beyond the paper): the learned mean policy, no exploration, no learning.
    exploit = RunOptions(
        mission_path=mission,
        out=args.out / "exploit",
        algorithm=None,
        trials=DEMO_EXPLOIT_TOURS,
        seed=DEMO_SEED,
        exploit_from=args.out,
        command=("ferry-gcs", *sys.argv[1:], "(exploit)"),
    )
    print(exploit_line(run_session(exploit)))
    return 0


def exploit_line(outcome: RunOutcome) -> str:
    """The demo's exploit summary: mean energy and length vs Reference, tours over d_max."""
    trials = outcome.trials
    e = sum(t.summary.energy_ratio for t in trials) / len(trials)
    d = sum(t.summary.length_ratio for t in trials) / len(trials)
    over = sum(bool(t.summary.overrun) for t in trials)
    return (
        f"exploit (learned mean policy, no exploration, {len(trials)} tours): energy "
        f"{e:.3f}x Ref, length {d:.3f}x Ref, {over} over d_max; run folder: "
        f"{outcome.store.path}"
    )
