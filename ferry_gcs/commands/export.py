"""``ferry-gcs export``: the latest learned tour of a run for other ground stations and maps.

``wpl`` (QGC WPL 110) and ``plan`` (QGroundControl, with the geofence and the firmware that flew
the run) carry the mission; ``geojson`` (RFC 7946) and ``kml`` carry the nodes, the tour, the
flown path of the last tour and the geofence for any map.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ferry_gcs.config import load_mission
from ferry_gcs.daemon.export import (
    LOITER_WARNING,
    learned_mission_items,
    plan_fence,
    plan_json,
    vehicle_identity,
    wpl_text,
)
from ferry_gcs.daemon.store import MISSION, RunStore
from ferry_gcs.errors import ConfigError

HELP = (
    "write the latest learned tour of a run: mission (QGC WPL 110, QGroundControl .plan) "
    "or map (GeoJSON, KML)"
)
FORMATS = ("wpl", "plan", "geojson", "kml")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("run_dir", type=Path, help="run folder of `ferry-gcs run`")
    parser.add_argument("--format", choices=FORMATS, required=True)
    parser.add_argument("--out", type=Path, required=True, help="file to write")


def main(args: argparse.Namespace) -> int:
    out: Path = args.out
    if out.is_dir():
        raise ConfigError(f"--out {out}: is a directory; give the file to write")
    if not out.parent.is_dir():
        raise ConfigError(f"--out {out}: directory {out.parent} does not exist")
    store = RunStore(args.run_dir)
    if args.format in ("geojson", "kml"):
        from ferry_gcs.daemon.maps import geojson_text, kml_text, run_features

        features = run_features(store)
        text = (geojson_text if args.format == "geojson" else kml_text)(features)
        _write(out, text)
        kinds = sorted({f["properties"]["kind"] for f in features["features"]})
        print(f"{args.out}: {len(features['features'])} features ({', '.join(kinds)})")
        return 0
    learned = learned_mission_items(store)
    if args.format == "wpl":
        text = wpl_text(learned.items, home_alt_amsl_m=learned.home_alt_amsl_m)
    else:
        text = plan_json(
            learned.items,
            home_alt_amsl_m=learned.home_alt_amsl_m,
            cruise_speed_mps=learned.cruise_speed_mps,
            fence=plan_fence(load_mission(store.file(MISSION))),
            vehicle=vehicle_identity(store),
        )
    _write(out, text)
    print(f"{args.out}: {len(learned.items) - 1} items ({learned.source})")
    print(f"ferry-gcs: warning: {LOITER_WARNING}", file=sys.stderr)
    return 0


def _write(out: Path, text: str) -> None:
    try:
        out.write_text(text, encoding="utf-8")
    except OSError as exc:
        raise ConfigError(f"--out {out}: cannot write it ({exc.strerror})") from None
