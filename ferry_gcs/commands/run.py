"""``ferry-gcs run``: the learning daemon over MAVLink (bundled SITL unless --connect)."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from ferry_gcs.daemon.records import TrialSummary
from ferry_gcs.daemon.session import RunOptions, RunOutcome, run_session
from ferry_gcs.errors import ConfigError
from ferry_gcs.learning import Algorithm
from ferry_gcs.mavlink.link import DEFAULT_BAUD

HELP = "fly learning tours over MAVLink, persisting every trial (bundled SITL unless --connect)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("mission", type=Path, help="mission.yaml")
    parser.add_argument(
        "--connect",
        metavar="URL",
        help="autopilot link (pymavlink URL); "
        "default: start the bundled ferry-sitl serve on a free loopback port",
    )
    parser.add_argument(
        "--field-connect",
        metavar="URL",
        help="separate link to a `ferry-sitl field` (radio and nodes)",
    )
    parser.add_argument(
        "--world", type=Path, help="world for the bundled SITL (default: the mission's world:)"
    )
    parser.add_argument(
        "--algorithm",
        choices=[a.value for a in Algorithm],
        help="the learner (required unless --exploit or --resume)",
    )
    parser.add_argument(
        "--exploit",
        type=Path,
        metavar="RUN_DIR",
        help="fly RUN_DIR's learned mean policy (waypoints and power policy "
        "after its last trial, no exploration) on every tour, learning "
        "nothing; --out is a new run folder",
    )
    parser.add_argument("--trials", type=int, required=True, help="the run's total trials")
    parser.add_argument("--out", type=Path, required=True, help="run folder")
    parser.add_argument("--resume", action="store_true", help="continue the run in --out")
    parser.add_argument(
        "--seed",
        type=int,
        help="seed of the agent and the bundled SITL (default: the mission's seed, else 0)",
    )
    parser.add_argument("--signing-key-file", type=Path, help="MAVLink 2 signing key (64 hex)")
    parser.add_argument(
        "--sitl-arg",
        action="append",
        default=[],
        metavar="ARG",
        help="extra flag for the bundled SITL, e.g. --sitl-arg=--loss=0.2",
    )
    parser.add_argument(
        "--ack-timeout-s",
        type=float,
        default=1.5,
        metavar="S",
        help="MAVLink answer timeout before a retry (default 1.5 s, the spec's)",
    )
    parser.add_argument(
        "--tour-timeout-s",
        type=float,
        default=120.0,
        metavar="S",
        help="watchdog on one tour's flight, start to end (default 120 s; a real "
        "aircraft at field scale needs several minutes)",
    )
    add_baud(parser)
    add_forward(parser)
    parser.add_argument("--quiet", action="store_true", help="no per-tour lines or progress bar")


def add_forward(parser: argparse.ArgumentParser) -> None:
    """``--forward URL [--forward-read-only]`` (run and demo): the live view."""
    parser.add_argument(
        "--forward",
        metavar="URL",
        help="relay the autopilot link to URL for a live view, e.g. "
        "udpout:127.0.0.1:14550 for QGroundControl or MAVProxy "
        "(docs/OPERATIONS.md)",
    )
    parser.add_argument(
        "--forward-read-only",
        action="store_true",
        help="drop what the --forward peer sends instead of passing it to the vehicle",
    )


def add_baud(parser: argparse.ArgumentParser) -> None:
    """``--baud N`` (run and mission): the serial line rate of device links."""
    parser.add_argument(
        "--baud",
        type=int,
        default=DEFAULT_BAUD,
        metavar="N",
        help=f"serial line rate for /dev/tty* links [bit/s] (default "
        f"{DEFAULT_BAUD}, the telemetry-radio rate; pymavlink's 115200 "
        f"is for USB; UDP/TCP ignore it)",
    )


def check_baud(baud: int) -> int:
    """``baud`` if positive; else ``ConfigError``."""
    if baud <= 0:
        raise ConfigError(f"--baud: expected a positive rate, got {baud}")
    return baud


def options_from_args(args: argparse.Namespace, argv: Sequence[str]) -> RunOptions:
    """The session options of a parsed ``run`` command line."""
    if args.trials < 1:
        raise ConfigError(f"--trials: expected a positive count, got {args.trials}")
    if args.algorithm is None and args.exploit is None and not args.resume:
        raise ConfigError("--algorithm: required (unless --exploit RUN_DIR or --resume)")
    if not args.ack_timeout_s > 0:
        raise ConfigError(f"--ack-timeout-s: expected a positive time, got {args.ack_timeout_s}")
    if not args.tour_timeout_s > 0:
        raise ConfigError(f"--tour-timeout-s: expected a positive time, got {args.tour_timeout_s}")
    return RunOptions(
        mission_path=args.mission,
        out=args.out,
        algorithm=args.algorithm,
        trials=args.trials,
        seed=args.seed,
        connect=args.connect,
        field_connect=args.field_connect,
        world=args.world,
        resume=args.resume,
        signing_key_file=args.signing_key_file,
        sitl_args=tuple(a for arg in args.sitl_arg for a in arg.split("=", 1)),
        ack_timeout_s=args.ack_timeout_s,
        tour_timeout_s=args.tour_timeout_s,
        baud=check_baud(args.baud),
        forward=args.forward,
        forward_read_only=args.forward_read_only,
        command=tuple(argv),
        exploit_from=args.exploit,
    )


def tour_line(s: TrialSummary, total: int, *, mean_energy_ratio: float | None = None) -> str:
    """One line per tour (trial numbers from 1): energy and length vs Reference, the run's
    mean energy so far vs Reference, overrun flag."""
    flag = "  OVERRUN" if s.overrun else ""
    retry = f"  ({s.attempts} attempts)" if s.attempts > 1 else ""
    so_far = f" (session mean {mean_energy_ratio:5.3f}x)" if mean_energy_ratio is not None else ""
    return (
        f"tour {s.trial + 1:>4}/{total}: energy {s.energy_ratio:6.3f}x Ref{so_far}  "
        f"length {s.length_ratio:5.3f}x Ref  reward {s.reward:12.1f}{flag}{retry}"
    )


def summary_table(outcome: RunOutcome) -> str:
    """The final table: Reference, first and last windows of the run."""
    trials = outcome.trials
    ref = outcome.reference
    n = len(trials)
    w = max(1, min(20, n // 2 or 1))
    rows: list[tuple[str, list[tuple[float, float, bool]]]] = [("Reference", [(1.0, 1.0, False)])]
    if trials:
        ratios = [
            (t.summary.energy_ratio, t.summary.length_ratio, t.summary.overrun) for t in trials
        ]
        rows += [(f"trials 1-{w}", ratios[:w]), (f"trials {n - w + 1}-{n}", ratios[-w:])]
    lines = [
        f"Reference: {ref.energy_j:.1f} J, {ref.length_m:.2f} m; d_max {outcome.d_max_m:.2f} m",
        f"{'window':<16}{'energy/Ref':>12}{'length/Ref':>12}{'overruns':>10}",
    ]
    for label, chunk in rows:
        e = sum(c[0] for c in chunk) / len(chunk)
        d = sum(c[1] for c in chunk) / len(chunk)
        over = sum(bool(c[2]) for c in chunk)
        lines.append(f"{label:<16}{e:>12.3f}{d:>12.3f}{over:>10d}")
    lines.append(f"run folder: {outcome.store.path}")
    return "\n".join(lines)


def execute(opts: RunOptions, *, quiet: bool) -> RunOutcome:
    """Run with the per-tour lines (unless quiet) and a tqdm bar (on a terminal); print the
    summary.

    The bar is drawn at the first finished tour, so every error found before (bad arguments,
    mission, world, link, the vehicle's home) is one line with no bar drawn ahead of it; on a
    pipe or file (stderr not a terminal) there is no bar at all, only the lines.
    """
    bar: Any = None
    energies: list[float] = []

    def on_trial(s: TrialSummary) -> None:
        nonlocal bar
        energies.append(s.energy_ratio)
        if quiet:
            return
        mean = sum(energies) / len(energies)
        line = tour_line(s, opts.trials, mean_energy_ratio=mean)
        if bar is None and sys.stderr.isatty():
            from tqdm import tqdm

            bar = tqdm(total=opts.trials, unit="tour", file=sys.stderr, leave=False)
        if bar is None:
            print(line, flush=True)
            return
        bar.n = s.trial + 1
        bar.write(line, file=sys.stdout)
        bar.set_postfix_str(
            f"last {s.energy_ratio:.3f}x, mean {mean:.3f}x Ref energy", refresh=False
        )
        bar.refresh()

    try:
        outcome = run_session(opts, on_trial=on_trial)
    finally:
        if bar is not None:
            bar.close()
    print(summary_table(outcome))
    return outcome


def main(args: argparse.Namespace) -> int:
    argv = ["ferry-gcs", *sys.argv[1:]] if sys.argv else ["ferry-gcs", "run"]
    execute(options_from_args(args, argv), quiet=args.quiet)
    return 0
