"""``ferry-gcs export --format geojson|kml`` and the .plan's fence and firmware, on a real run
folder: a field-scale run (geofence polygon + radius) flown by the scripted vehicle, with the
autopilot's HEARTBEAT (PX4) and a few GLOBAL_POSITION_INT fixes of the last tour in its tlog."""

from __future__ import annotations

import itertools
import json
import math
import struct
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import ferry_dialect
from ferry_dialect.v20 import ferry as dialect
from ferry_gcs.cli import main
from ferry_gcs.config import MissionSpec, load_mission
from ferry_gcs.daemon.maps import CIRCLE_VERTICES
from ferry_gcs.daemon.service import DaemonSettings, LearningDaemon
from ferry_gcs.daemon.store import ResumePoint, RunStore
from ferry_gcs.geo import enu_to_lat_lon_e7, lat_lon_e7_to_enu
from sitl_sim.worldfile import load_world
from tests.daemon.lab_vehicle import LabVehicle

ROOT = Path(__file__).resolve().parents[2]
FIELD = ROOT / "missions" / "field_scale"
FIXES_M = [(-300.0, 10.0), (-100.0, 60.0), (40.0, 80.0), (200.0, 40.0), (350.0, 5.0)]


def _tlog(path: Path, mission: MissionSpec, start_s: float, end_s: float) -> None:
    ferry_dialect.install()
    mav = dialect.MAVLink(None, srcSystem=1, srcComponent=1)
    mav.robust_parsing = True
    out = bytearray()

    def rec(t_s: float, msg: Any) -> None:
        out.extend(struct.pack(">Q", int(t_s * 1e6) & ~3) + msg.pack(mav))

    rec(start_s - 1.0, dialect.MAVLink_heartbeat_message(1, 12, 0, 0, 4, 3))  # PX4 fixed wing
    for t, (x, y) in zip(np.linspace(start_s, end_s, len(FIXES_M) + 2)[1:-1], FIXES_M, strict=True):
        lat, lon = enu_to_lat_lon_e7(mission.origin, x, y)
        rec(
            float(t),
            dialect.MAVLink_global_position_int_message(0, lat, lon, 0, 100_000, 0, 0, 0, 0),
        )
    path.write_bytes(bytes(out))


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    mission = load_mission(FIELD / "mission.yaml")
    world = load_world(FIELD / "world.yaml").world
    store = RunStore(tmp_path_factory.mktemp("maps") / "run")
    store.create(
        mission=mission, command=["test"], seeds={"gcs": 2, "sitl": 2, "algorithm": "pgrl"}
    )
    LearningDaemon(
        mission,
        store,
        LabVehicle(world, mission, seed=2),
        DaemonSettings(algorithm="pgrl", trials=2, seed=2),
    ).run(ResumePoint(trials=(), checkpoint=None, reference=None))
    last = store.trials()[-1]
    _tlog(store.file("traffic.tlog"), mission, *last.wall_s)
    return store.path


def _position(p: Any) -> None:
    assert isinstance(p, list) and len(p) in (2, 3) and all(isinstance(v, float) for v in p)
    assert -180.0 <= p[0] <= 180.0 and -90.0 <= p[1] <= 90.0  # [longitude, latitude]


def _check_rfc7946(doc: dict[str, Any]) -> None:
    """The structure RFC 7946 requires of a FeatureCollection of these geometry types."""
    assert doc["type"] == "FeatureCollection" and isinstance(doc["features"], list)
    assert "crs" not in doc  # §4: no CRS member; WGS84 lon/lat is implied
    for f in doc["features"]:
        assert f["type"] == "Feature" and isinstance(f["properties"], dict)
        g = f["geometry"]
        if g["type"] == "Point":
            _position(g["coordinates"])
        elif g["type"] == "LineString":
            assert len(g["coordinates"]) >= 2
            for p in g["coordinates"]:
                _position(p)
        else:
            assert g["type"] == "Polygon"
            for ring in g["coordinates"]:
                assert len(ring) >= 4 and ring[0] == ring[-1]  # §3.1.6: closed linear rings
                for p in ring:
                    _position(p)
            outer = g["coordinates"][0]
            area = sum(a[0] * b[1] - b[0] * a[1] for a, b in itertools.pairwise(outer))
            assert area > 0  # exterior ring counter-clockwise (right-hand rule)


def _enu(mission: MissionSpec, p: list[float]) -> tuple[float, float]:
    return lat_lon_e7_to_enu(mission.origin, round(p[1] * 1e7), round(p[0] * 1e7))


def test_geojson_is_rfc7946_and_round_trips_to_the_run(
    run_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "tour.geojson"
    assert main(["export", str(run_dir), "--format", "geojson", "--out", str(out)]) == 0
    assert capsys.readouterr().out.startswith(f"{out}: ")
    doc = json.loads(out.read_text())
    _check_rfc7946(doc)
    assert json.loads(json.dumps(doc)) == doc
    mission = load_mission(run_dir / "mission.yaml")
    store = RunStore(run_dir)
    by_kind: dict[str, list[dict[str, Any]]] = {}
    for f in doc["features"]:
        by_kind.setdefault(f["properties"]["kind"], []).append(f)
    assert set(by_kind) == {"node", "tour", "start", "waypoint", "end", "flown", "geofence"}
    # nodes: assumed (mission) and true (the world the bundled SITL would fly)
    nodes = {(f["properties"]["id"], f["properties"]["position"]): f for f in by_kind["node"]}
    assert set(nodes) == {("n1", "assumed"), ("n1", "true")}
    x, y = _enu(mission, nodes[("n1", "assumed")]["geometry"]["coordinates"])
    assert math.dist((x, y), mission.nodes[0].assumed_position_m) < 0.01
    # the tour: start, θ_w after the last trial (clamped into the fence), end
    tour = by_kind["tour"][0]["geometry"]["coordinates"]
    want = [mission.start_m, *store.trials()[-1].theta_waypoints_after_m, mission.end_m]
    assert len(tour) == len(want)
    for p, w in zip(tour, want, strict=True):
        assert math.dist(_enu(mission, p), w) < 0.01
    assert by_kind["tour"][0]["properties"]["source"] == "theta_w after trial 2"
    # the flown path of the last tour: the tlog's fixes, in order
    flown = by_kind["flown"][0]
    assert flown["properties"] == {"kind": "flown", "tour": "tour 2", "fixes": len(FIXES_M)}
    for p, w in zip(flown["geometry"]["coordinates"], FIXES_M, strict=True):
        assert math.dist(_enu(mission, p), w) < 0.05
    # the fence: its polygon, and its radius as a 72-gon about the origin
    shapes = {f["properties"]["shape"]: f for f in by_kind["geofence"]}
    ring = shapes["polygon"]["geometry"]["coordinates"][0]
    corners = {tuple(round(v) for v in _enu(mission, p)) for p in ring}
    assert corners == {(-500, -400), (500, -400), (500, 400), (-500, 400)}
    circle = shapes["circle"]["geometry"]["coordinates"][0]
    assert len(circle) == CIRCLE_VERTICES + 1
    assert all(abs(math.hypot(*_enu(mission, p)) - 600.0) < 0.05 for p in circle)


def test_kml_holds_the_same_features(run_dir: Path, tmp_path: Path) -> None:
    gj, kml = tmp_path / "t.geojson", tmp_path / "t.kml"
    assert main(["export", str(run_dir), "--format", "geojson", "--out", str(gj)]) == 0
    assert main(["export", str(run_dir), "--format", "kml", "--out", str(kml)]) == 0
    doc = json.loads(gj.read_text())
    ns = {"k": "http://www.opengis.net/kml/2.2"}
    marks = ET.parse(kml).getroot().findall("k:Document/k:Placemark", ns)
    assert len(marks) == len(doc["features"])
    for mark, f in zip(marks, doc["features"], strict=True):
        text = mark.find(".//k:coordinates", ns).text.split()
        coords = [[float(v) for v in t.split(",")] for t in text]
        g = f["geometry"]
        want = (
            [g["coordinates"]]
            if g["type"] == "Point"
            else g["coordinates"]
            if g["type"] == "LineString"
            else g["coordinates"][0]
        )
        assert np.allclose(coords, want, atol=1e-9)
    names = [m.find("k:name", ns).text for m in marks]
    assert "node n1 (true)" in names and "flown path, tour 2" in names
    assert "geofence polygon" in names and "waypoint 1" in names


def test_plan_carries_the_fence_and_the_firmware_and_warns_about_loiters(
    run_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "t.plan"
    assert main(["export", str(run_dir), "--format", "plan", "--out", str(out)]) == 0
    err = capsys.readouterr().err
    assert "NAV_LOITER_UNLIM items circle until released" in err and err.count("\n") == 1
    plan = json.loads(out.read_text())
    assert (plan["mission"]["firmwareType"], plan["mission"]["vehicleType"]) == (12, 1)  # PX4
    fence = plan["geoFence"]
    mission = load_mission(run_dir / "mission.yaml")
    assert fence["version"] == 2 and len(fence["polygons"]) == 1 and len(fence["circles"]) == 1
    poly = fence["polygons"][0]
    assert poly["inclusion"] is True and len(poly["polygon"]) == 4
    for (lat, lon), xy in zip(poly["polygon"], mission.geofence.polygon_m, strict=True):
        assert (
            math.dist(lat_lon_e7_to_enu(mission.origin, round(lat * 1e7), round(lon * 1e7)), xy)
            < 0.05
        )
    circle = fence["circles"][0]
    assert circle["inclusion"] is True and circle["circle"]["radius"] == 600.0
    assert circle["circle"]["center"] == [mission.origin.lat_deg, mission.origin.lon_deg]
