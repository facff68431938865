"""``ferry-gcs replay``: re-run the learner over a run's trials.jsonl and check every update."""

from __future__ import annotations

import argparse
from pathlib import Path

from ferry_gcs.daemon.session import draw_plots
from ferry_gcs.daemon.store import RunStore
from ferry_gcs.replay import energy_ratios, parse_rescore, replay_run, rescore

HELP = "re-run the learner over a run folder's logged tours; check, summarise, redraw, rescore"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("run_dir", type=Path, help="run folder of `ferry-gcs run`")
    parser.add_argument(
        "--rescore",
        metavar="d_max=M,rho=R",
        help="also score the logged tours under another reward (eq. 7)",
    )
    parser.add_argument("--no-plots", action="store_true", help="do not redraw the plots")


def main(args: argparse.Namespace) -> int:
    if args.rescore:  # a typo is reported before the (long) replay, not after it
        parse_rescore(args.rescore, d_max_m=1.0, rho=1.0)
    result = replay_run(args.run_dir)
    ratios = energy_ratios(result.records, result.reference)
    n = len(ratios)
    w = max(1, min(20, n // 2 or 1))
    print(
        f"replayed {result.trials} trials of {args.run_dir}: "
        f"{'every update reproduced exactly' if result.ok else 'MISMATCH'}"
    )
    if result.settings_note:
        print(f"  {result.settings_note}")
    for line in result.mismatches[:20]:
        print(f"  {line}")
    if result.final_state_matches is not None:
        print(f"final agent state equals the checkpoint: {result.final_state_matches}")
    if n:
        print(
            f"energy/Reference: trials 1-{w} {sum(ratios[:w]) / w:.3f}, "
            f"trials {n - w + 1}-{n} {sum(ratios[-w:]) / w:.3f}"
        )
    if args.rescore:
        d_max_m, rho = parse_rescore(
            args.rescore, d_max_m=float(result.reference.d_max_m), rho=result.mission.learner.rho
        )
        scored = rescore(result.records, d_max_m=d_max_m, rho=rho)
        mean = sum(scored.rewards) / max(1, len(scored.rewards))
        print(
            f"rescored with d_max={d_max_m:g} m, rho={rho:g}: mean reward {mean:.1f}, "
            f"{scored.overruns} of {len(scored.rewards)} tours over d_max"
        )
        for rec, r in zip(result.records, scored.rewards, strict=True):
            before = rec.update.reward
            print(f"  trial {rec.trial + 1:>4}: reward {before:12.1f} -> {r:12.1f}")
    if not args.no_plots:
        draw_plots(RunStore(args.run_dir), result.mission, list(result.records), result.reference)
    return 0 if result.ok else 1
