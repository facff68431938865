"""A run on a map: GeoJSON (RFC 7946) and KML of the learned tour.

``run_features(store)`` collects, in WGS84, what the run folder knows: the nodes (assumed, and
true for a bundled-SITL run whose world file is readable), the exported tour (start, the learned
waypoints θ_w clamped into the fence, end), the flown path of the last tour (GLOBAL_POSITION_INT
fixes from traffic.tlog) and the geofence. ``geojson_text`` and ``kml_text`` write the same
features, so the two formats cannot disagree.

GeoJSON positions are [longitude, latitude] in degrees (RFC 7946 §3.1.1), polygons are closed
rings, counter-clockwise outside (§3.1.6). KML coordinates are "lon,lat" too.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any
from xml.sax.saxutils import escape

from ferry_gcs.config import MissionSpec, load_mission
from ferry_gcs.daemon.export import learned_tour
from ferry_gcs.daemon.store import MISSION, TLOG, RunStore
from ferry_gcs.daemon.track import position_fixes, track_between
from ferry_gcs.geo import enu_to_lat_lon_deg

__all__ = ["CIRCLE_VERTICES", "geojson_text", "kml_text", "run_features", "true_node_positions"]

CIRCLE_VERTICES = 72
"""A fence circle as a polygon of this many vertices (GeoJSON has no circle)."""


def _pos(mission: MissionSpec, xy: Sequence[float]) -> list[float]:
    lat, lon = enu_to_lat_lon_deg(mission.origin, float(xy[0]), float(xy[1]))
    return [round(lon, 9), round(lat, 9)]


def _feature(geometry: dict[str, Any], **props: Any) -> dict[str, Any]:
    return {"type": "Feature", "geometry": geometry, "properties": props}


def _ring(mission: MissionSpec, pts_m: Sequence[Sequence[float]]) -> list[list[float]]:
    pts = [tuple(map(float, p)) for p in pts_m]
    # Shoelace in ENU (x east, y north): a negative area is clockwise; make it CCW.
    area = sum(x0 * y1 - x1 * y0 for (x0, y0), (x1, y1) in zip(pts, pts[1:] + pts[:1], strict=True))
    if area < 0:
        pts.reverse()
    ring = [_pos(mission, p) for p in pts]
    return [*ring, ring[0]]


def true_node_positions(
    world: Path | None, mission: MissionSpec
) -> list[tuple[float, float]] | None:
    """The true (x, y) [m] of the mission's nodes (mission order) from a world file, or None.

    Read as plain YAML for the figure only (the learner never sees it); None when the file is
    missing, unreadable or lacks one of the mission's nodes.
    """
    if world is None or not Path(world).is_file():
        return None
    import yaml

    try:
        data = yaml.safe_load(Path(world).read_text(encoding="utf-8"))
        by_id = {
            str(n["id"]): (float(n["position_m"][0]), float(n["position_m"][1]))
            for n in data["nodes"]
        }
        return [by_id[i] for i in mission.node_ids]
    except (OSError, yaml.YAMLError, KeyError, TypeError, IndexError, ValueError):
        return None


def run_features(store: RunStore) -> dict[str, Any]:
    """The run as a GeoJSON FeatureCollection (a dict)."""
    mission = load_mission(store.file(MISSION))
    tour, source = learned_tour(store)
    feats: list[dict[str, Any]] = []
    for node in mission.nodes:
        feats.append(
            _feature(
                {"type": "Point", "coordinates": _pos(mission, node.assumed_position_m)},
                kind="node",
                id=node.id,
                position="assumed",
                req_bits=node.req_bits,
            )
        )
    seeds = store.read_json("seeds.json") or {}
    true_m = (
        true_node_positions(mission.world_path, mission) if seeds.get("sitl") is not None else None
    )
    for node, xy in zip(mission.nodes, true_m or (), strict=False):
        feats.append(
            _feature(
                {"type": "Point", "coordinates": _pos(mission, xy)},
                kind="node",
                id=node.id,
                position="true",
            )
        )
    path = [tour.start_m, *tour.waypoints_m, tour.end_m]
    feats.append(
        _feature(
            {"type": "LineString", "coordinates": [_pos(mission, p) for p in path]},
            kind="tour",
            source=source,
            altitude_m=tour.altitude_m,
        )
    )
    feats.append(
        _feature({"type": "Point", "coordinates": _pos(mission, tour.start_m)}, kind="start")
    )
    for k, w in enumerate(tour.waypoints_m, start=1):
        feats.append(
            _feature(
                {"type": "Point", "coordinates": _pos(mission, w)},
                kind="waypoint",
                visit=k,
                loiter_radius_m=tour.loiter_radius_m,
                clockwise=tour.clockwise,
            )
        )
    feats.append(_feature({"type": "Point", "coordinates": _pos(mission, tour.end_m)}, kind="end"))
    flown = _last_flown(store, mission)
    if flown is not None:
        label, track = flown
        feats.append(
            _feature(
                {"type": "LineString", "coordinates": [_pos(mission, p) for p in track]},
                kind="flown",
                tour=label,
                fixes=len(track),
            )
        )
    fence = mission.geofence
    if fence is not None and fence.polygon_m:
        feats.append(
            _feature(
                {"type": "Polygon", "coordinates": [_ring(mission, fence.polygon_m)]},
                kind="geofence",
                shape="polygon",
            )
        )
    if fence is not None and fence.max_radius_m is not None:
        r = fence.max_radius_m
        circle = [
            (
                r * math.cos(2 * math.pi * k / CIRCLE_VERTICES),
                r * math.sin(2 * math.pi * k / CIRCLE_VERTICES),
            )
            for k in range(CIRCLE_VERTICES)
        ]
        feats.append(
            _feature(
                {"type": "Polygon", "coordinates": [_ring(mission, circle)]},
                kind="geofence",
                shape="circle",
                radius_m=r,
                center=_pos(mission, (0.0, 0.0)),
            )
        )
    return {"type": "FeatureCollection", "name": mission.name, "features": feats}


def _last_flown(store: RunStore, mission: MissionSpec) -> tuple[str, list[list[float]]] | None:
    trials = store.trials()
    last = trials[-1] if trials else store.reference()
    if last is None:
        return None
    track = track_between(position_fixes(store.file(TLOG), mission.origin), *last.wall_s)
    if len(track) < 2:
        return None
    return (f"tour {trials[-1].trial + 1}" if trials else "Reference"), track


def geojson_text(collection: dict[str, Any]) -> str:
    """RFC 7946 GeoJSON text."""
    return json.dumps(collection, indent=1) + "\n"


_KML_STYLE = {
    "node": "node",
    "waypoint": "waypoint",
    "start": "endpoint",
    "end": "endpoint",
    "tour": "tour",
    "flown": "flown",
    "geofence": "fence",
}
_KML_STYLES = """  <Style id="node"><IconStyle><color>ff000000</color></IconStyle></Style>
  <Style id="waypoint"><IconStyle><color>ff0000ff</color></IconStyle></Style>
  <Style id="endpoint"><IconStyle><color>ff00aa00</color></IconStyle></Style>
  <Style id="tour"><LineStyle><color>ff0000ff</color><width>2</width></LineStyle></Style>
  <Style id="flown"><LineStyle><color>ffff7f00</color><width>2</width></LineStyle></Style>
  <Style id="fence"><LineStyle><color>ff0080ff</color><width>2</width></LineStyle>
    <PolyStyle><fill>0</fill></PolyStyle></Style>
"""


def _kml_coords(positions: Sequence[Sequence[float]]) -> str:
    return " ".join(f"{lon:.9f},{lat:.9f}" for lon, lat in positions)


def _kml_name(props: dict[str, Any]) -> str:
    kind = props["kind"]
    if kind == "node":
        return f"node {props['id']} ({props['position']})"
    if kind == "waypoint":
        return f"waypoint {props['visit']}"
    if kind == "flown":
        return f"flown path, {props['tour']}"
    if kind == "geofence":
        return f"geofence {props['shape']}"
    if kind == "tour":
        return f"tour mission ({props['source']})"
    return str(kind)


def kml_text(collection: dict[str, Any]) -> str:
    """KML 2.2 of the same features (Google Earth, QGIS, most map apps)."""
    marks = []
    for f in collection["features"]:
        g, props = f["geometry"], f["properties"]
        if g["type"] == "Point":
            geom = f"<Point><coordinates>{_kml_coords([g['coordinates']])}</coordinates></Point>"
        elif g["type"] == "LineString":
            geom = (
                f"<LineString><tessellate>1</tessellate><coordinates>"
                f"{_kml_coords(g['coordinates'])}</coordinates></LineString>"
            )
        else:
            geom = (
                f"<Polygon><outerBoundaryIs><LinearRing><coordinates>"
                f"{_kml_coords(g['coordinates'][0])}</coordinates></LinearRing>"
                f"</outerBoundaryIs></Polygon>"
            )
        data = "".join(
            f'<Data name="{escape(str(k))}"><value>{escape(str(v))}</value></Data>'
            for k, v in props.items()
        )
        marks.append(
            f"  <Placemark><name>{escape(_kml_name(props))}</name>"
            f"<styleUrl>#{_KML_STYLE[props['kind']]}</styleUrl>"
            f"<ExtendedData>{data}</ExtendedData>{geom}</Placemark>"
        )
    return (
        '<?xml version="1.0" encoding="UTF-8"?>\n'
        '<kml xmlns="http://www.opengis.net/kml/2.2">\n<Document>\n'
        f"  <name>{escape(str(collection['name']))}</name>\n{_KML_STYLES}"
        + "\n".join(marks)
        + "\n</Document>\n</kml>\n"
    )
