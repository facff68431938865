"""``ferry-gcs export``: the latest learned mission as QGC WPL 110 or a QGroundControl .plan."""

from __future__ import annotations

import argparse
from pathlib import Path

from ferry_gcs.daemon.export import learned_mission_items, plan_json, wpl_text
from ferry_gcs.daemon.store import RunStore

HELP = "write the latest learned tour mission of a run as QGC WPL 110 or QGroundControl .plan"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("run_dir", type=Path, help="run folder of `ferry-gcs run`")
    parser.add_argument("--format", choices=("wpl", "plan"), required=True)
    parser.add_argument("--out", type=Path, required=True, help="file to write")


def main(args: argparse.Namespace) -> int:
    learned = learned_mission_items(RunStore(args.run_dir))
    if args.format == "wpl":
        text = wpl_text(learned.items, home_alt_amsl_m=learned.home_alt_amsl_m)
    else:
        text = plan_json(learned.items, home_alt_amsl_m=learned.home_alt_amsl_m,
                         cruise_speed_mps=learned.cruise_speed_mps)
    args.out.write_text(text, encoding="utf-8")
    print(f"{args.out}: {len(learned.items) - 1} items ({learned.source})")
    return 0
