"""``ferry-gcs experiment NAME``: the paper's figures reproduced in-process (no MAVLink)."""

from __future__ import annotations

import argparse
import dataclasses
import shlex
import sys
import time
from pathlib import Path

from ferry_gcs.errors import ConfigError
from ferry_gcs.experiments.protocols import (
    PROTOCOLS,
    VARIANTS,
    paper_radio,
    protocol,
    split_variant,
)
from ferry_gcs.experiments.report import write_outputs
from ferry_gcs.experiments.runner import run_lab
from ferry_gcs.experiments.summary import window_title
from ferry_gcs.learning.config import PAPER_LITERAL

__all__ = ["HELP", "add_arguments", "main"]

HELP = "reproduce the paper's figures in-process: single-node, learning-rate or transfer"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Flags of ``ferry-gcs experiment``."""
    parser.add_argument("name", choices=sorted(PROTOCOLS), help="which experiment (figure)")
    parser.add_argument("--experiments", type=int, default=50, help="E: experiments (default 50)")
    parser.add_argument("--runs", type=int, default=100, help="R: runs per experiment (100)")
    parser.add_argument(
        "--trials", type=int, default=None, help="T: trials per run (100; 200 for transfer)"
    )
    parser.add_argument("--seed", type=int, default=0, help="root seed of every stream")
    parser.add_argument("--out", type=Path, required=True, help="output folder")
    parser.add_argument("--jobs", type=int, default=1, help="worker processes (default 1)")
    parser.add_argument(
        "--search-runs",
        type=int,
        default=1,
        help="runs per experiment that also get the best-policy search (1)",
    )
    parser.add_argument(
        "--cluster",
        metavar="ADDRESS",
        default=None,
        help="run the experiments as Dask tasks: local:N (a LocalCluster of N "
        "workers on 127.0.0.1) or tcp://HOST:PORT (needs the cluster extra)",
    )
    parser.add_argument(
        "--algorithms",
        metavar="A,B,...",
        default=None,
        help="fly only these of the experiment's algorithms (Reference is always "
        "flown: every ratio is taken against it); an algorithm's numbers do "
        "not depend on which others fly",
    )
    parser.add_argument(
        "--config",
        choices=("default", "paper"),
        default="default",
        help="learner and node settings: the defaults, or the paper-literal ones "
        "(Θ's plain step, a constant α_e, Transfer learning on, R_T from -30 dB in 1 dB "
        "units, eq. (13)'s std σ not scaled by the sigmoid; docs/MODEL.md); "
        "ALGO/paper and ALGO/plain in "
        "--algorithms fly a variant beside the default lanes",
    )
    parser.add_argument("--quiet", action="store_true", help="no progress bar")


def _check(args: argparse.Namespace) -> None:
    for flag in ("experiments", "runs", "jobs"):
        if getattr(args, flag) < 1:
            raise ConfigError(f"--{flag}: must be ≥ 1, got {getattr(args, flag)}")
    if args.trials is not None and args.trials < 1:
        raise ConfigError(f"--trials: must be ≥ 1, got {args.trials}")
    if args.search_runs < 0:
        raise ConfigError(f"--search-runs: must be ≥ 0, got {args.search_runs}")
    if args.cluster is not None:
        from ferry_gcs.experiments.cluster import local_workers

        local_workers(args.cluster)  # ConfigError on a malformed address
    if args.out.exists() and not args.out.is_dir():
        raise ConfigError(f"{args.out}: --out: exists and is not a folder")


def _algorithms(name: str, wanted: str) -> tuple[str, ...]:
    """--algorithms: a subset of the protocol's, in the protocol's order, Reference first;
    a variant ALGO/VARIANT (protocols.VARIANTS) right after ALGO's place."""
    offered = protocol(name).algorithms
    asked = [a.strip() for a in wanted.split(",") if a.strip()]
    for a in asked:
        try:
            base, _ = split_variant(a)
        except ValueError as exc:
            raise ConfigError(f"--algorithms: {exc}") from None
        if base not in offered or (base == "reference" and a != base):
            raise ConfigError(
                f"--algorithms: {a!r} is not an algorithm of {name} "
                f"({', '.join(offered)}; variants ALGO/{'|'.join(VARIANTS)})"
            )
    return tuple(
        a
        for base in offered
        for a in (
            [base]
            if base == "reference"
            else sorted(
                dict.fromkeys(x for x in asked if split_variant(x)[0] == base),
                key=lambda x: x != base,
            )
        )
    )


def main(args: argparse.Namespace) -> int:
    """Run the experiment, write results.json, summary.md and the plots; print a short table."""
    _check(args)
    spec = protocol(args.name, **(PAPER_LITERAL if args.config == "paper" else {}))
    if args.config == "paper":
        # The nodes' side of the paper-literal reading: eq. (13) as printed (PAPER_RADIO).
        spec = dataclasses.replace(spec, radio=paper_radio(spec.radio))
    if args.algorithms is not None:
        spec = dataclasses.replace(spec, algorithms=_algorithms(args.name, args.algorithms))
    trials = args.trials if args.trials is not None else spec.default_trials
    total = args.experiments * args.runs * trials
    command = "ferry-gcs experiment " + shlex.join(
        [
            args.name,
            "--experiments",
            str(args.experiments),
            "--runs",
            str(args.runs),
            "--trials",
            str(trials),
            "--seed",
            str(args.seed),
            "--out",
            str(args.out),
            "--jobs",
            str(args.jobs),
            "--search-runs",
            str(args.search_runs),
            *(["--cluster", args.cluster] if args.cluster else []),
            *(["--algorithms", ",".join(spec.algorithms)] if args.algorithms is not None else []),
            *(["--config", args.config] if args.config != "default" else []),
        ]
    )
    bar = None
    if not args.quiet and sys.stderr.isatty():  # on a pipe or file a bar is only noise
        from tqdm import tqdm

        bar = tqdm(total=total, unit="trial", desc=args.name, file=sys.stderr)
    t0 = time.perf_counter()
    try:
        progress = None if bar is None else bar.update
        if args.cluster is not None:
            import logging

            from ferry_gcs.experiments.cluster import run_lab_on_cluster

            # Dask logs every worker start/stop at INFO; the CLI shows warnings and up.
            logging.getLogger("distributed").setLevel(logging.WARNING)

            lab = run_lab_on_cluster(
                spec,
                address=args.cluster,
                seed=args.seed,
                n_experiments=args.experiments,
                n_runs=args.runs,
                n_trials=trials,
                search_runs=args.search_runs,
                progress=progress,
            )
        else:
            lab = run_lab(
                spec,
                seed=args.seed,
                n_experiments=args.experiments,
                n_runs=args.runs,
                n_trials=trials,
                jobs=args.jobs,
                search_runs=args.search_runs,
                progress=progress,
            )
    finally:
        if bar is not None:
            bar.close()
    wall_s = time.perf_counter() - t0
    body = write_outputs(lab, args.out, command=command)
    # The summary is printed with --quiet too: it hides the progress bar only.
    late = window_title("late", body["windows"]["runs"]["late"])
    last = window_title("last21", body["windows"]["trials"]["last21"])
    print(
        f"{args.name}: {total} experiment-trials in {wall_s:.1f} s; {late}, {last} "
        f"(energy/Ref, length/Ref, overrun fraction):"
    )
    for algo in body["algorithms"]:
        s = body["summary"][algo]["late"]["last21"]
        x = body["exploit"][algo]["late"]
        print(
            f"  {algo:<11} {s['energy_ratio']:.3f}  {s['length_ratio']:.3f}  "
            f"{s['overrun_fraction']:.3f}   exploit {x['energy_ratio']:.3f}  "
            f"{x['length_ratio']:.3f}  {x['overruns']}/{x['tours']} over"
        )
    print(f"wrote {args.out / 'results.json'}, summary.md, {len(body['plots'])} plots")
    return 0
