"""End to end over real UDP: a pymavlink GCS pushes params, uploads a tour, flies it, and the
report equals ``sitl_sim.core.fly_tours`` flown in-process on the decoded mission."""

from __future__ import annotations

import dataclasses
import time

import numpy as np
import pymap3d
import pytest

from sitl_sim.core.batch import fly_tours
from sitl_sim.core.tour import ServiceMode, TourPlan
from sitl_sim.worldfile import load_world
from tests.patience import answer_wait_s
from tests.sitl.conftest import command, download, gcs, set_param, upload

pytestmark = pytest.mark.integration


def e7(origin, x_m: float, y_m: float) -> tuple[int, int]:
    lat, lon, _ = pymap3d.enu2geodetic(x_m, y_m, 0.0, origin.lat_deg, origin.lon_deg, origin.alt_m)
    return int(round(lat * 1e7)), int(round(lon * 1e7))


def local(origin, lat_e7: int, lon_e7: int) -> tuple[float, float]:
    e, n, _ = pymap3d.geodetic2enu(
        lat_e7 * 1e-7, lon_e7 * 1e-7, origin.alt_m, origin.lat_deg, origin.lon_deg, origin.alt_m
    )
    return float(e), float(n)


def tour_items(loaded, waypoint_m: tuple[float, float]) -> list[dict]:
    o, w = loaded.origin, loaded.world

    def item(seq: int, cmd: int, xy: tuple[float, float], p3: float = 0.0) -> dict:
        lat, lon = e7(o, *xy)
        return dict(
            seq=seq,
            frame=6,
            command=cmd,
            current=0,
            autocontinue=1,
            param1=0.0,
            param2=0.0,
            param3=p3,
            param4=0.0,
            x=lat,
            y=lon,
            z=3.0,
            mission_type=0,
        )

    r_m = w.aircraft.turn_radius_m
    return [
        item(0, 16, (0.0, 0.0)),
        item(1, 16, w.start_m),
        item(2, 17, waypoint_m, r_m),
        item(3, 16, w.end_m),
    ]


def collect_report(conn, tour_id: int, timeout_s: float = 10.0):
    """The report of ``tour_id``, expected within ``timeout_s`` (+ ``answer_wait_s``'s patience)."""
    deadline = time.monotonic() + answer_wait_s(timeout_s)
    summary, nodes = None, {}
    while time.monotonic() < deadline:
        msg = conn.recv_match(
            type=["FERRY_TOUR_SUMMARY", "FERRY_TOUR_NODE"], blocking=True, timeout=0.5
        )
        if msg is None or msg.tour_id != tour_id:
            continue
        if msg.get_type() == "FERRY_TOUR_SUMMARY":
            summary = msg
        else:
            nodes[msg.node_index] = msg
        if summary is not None and len(nodes) == summary.node_count:
            return summary, [nodes[j] for j in range(summary.node_count)]
    raise AssertionError("no report")


def test_tour_report_equals_fly_tours(sitl, world_path) -> None:
    loaded = load_world(world_path)
    port, proc = sitl("--speedup", "max", "--seed", "11")
    conn = gcs(port)
    node = loaded.world.nodes[0]
    waypoint_m = (node.position_m[0] + 0.7, node.position_m[1] - 0.4)
    params = {"P_TARGET": 0.8, "RT_DB": -12.0, "SIGMA": 0.2, "PHI": 1.0}
    for name, value in params.items():
        assert set_param(conn, 25, name, value) == pytest.approx(value, rel=1e-7)
    assert set_param(conn, 25, "P_TARGET", 1.5) == pytest.approx(0.8, rel=1e-7)  # refused
    assert set_param(conn, 191, "D_MAX_M", 120.0) == 120.0
    assert set_param(conn, 191, "TOUR_ID", 7.0) == 7.0
    items = tour_items(loaded, waypoint_m)
    assert upload(conn, items) == 0
    got = download(conn)
    # As ArduPlane 4.6 reads back: frame 3 for the uploaded 6, the radius in whole metres.
    assert [(g.command, g.frame) for g in got[1:]] == [(16, 3), (17, 3), (16, 3)]
    assert [(g.x, g.y) for g in got[1:]] == [(i["x"], i["y"]) for i in items[1:]]
    assert got[2].param3 == float(int(items[2]["param3"]))

    assert command(conn, 176, 1, 10) == 0  # DO_SET_MODE AUTO
    t0 = time.monotonic()
    assert command(conn, 400, 1) == 0  # arm: armed in AUTO at seq 1 starts the tour
    summary, nodes = collect_report(conn, 7)
    wall_s = time.monotonic() - t0
    print(
        f"\nmax-speed single-node tour: {summary.duration_s:.2f} s simulated, "
        f"{wall_s:.3f} s wall (arm -> report, including the link)"
    )

    # The same tour in-process: waypoints decoded from the mission's degE7 exactly as sent.
    o = loaded.origin
    world = dataclasses.replace(
        loaded.world, start_m=local(o, got[1].x, got[1].y), end_m=local(o, got[3].x, got[3].y)
    )
    f32 = {k: float(np.float32(v)) for k, v in params.items()}
    plan = TourPlan(
        waypoints_m=np.array([local(o, got[2].x, got[2].y)]),
        served_node=np.array([0]),
        mode=ServiceMode.LEARNING,
        p_target_frac=np.array([f32["P_TARGET"]]),
        rt_db=np.array([f32["RT_DB"]]),
        sigma_frac=np.array([f32["SIGMA"]]),
        phi_per_db=np.array([f32["PHI"]]),
        d_max_m=120.0,
    )
    ref = fly_tours([world], [plan], [np.random.default_rng([11, 7])]).lane(0)
    assert summary.length_m == pytest.approx(ref.length_m, rel=1e-6)
    assert summary.duration_s == pytest.approx(ref.duration_s, rel=1e-6)
    assert nodes[0].energy_j == pytest.approx(float(ref.energy_j[0]), rel=1e-6)
    assert nodes[0].delivered_bits == pytest.approx(20.0)
    assert nodes[0].eligibility_p_target == pytest.approx(
        float(ref.eligibility[0, 0]), rel=1e-6, abs=1e-9
    )
    assert summary.flags == 4 and summary.d_max_m == 120.0 and summary.node_count == 1
    # Lock-step at max speed beats real time (by far: the speed figure is a benchmark's);
    # a fixed wall-clock window would fail on a busy machine.
    assert ref.energy_j[0] > 0.0 and wall_s < summary.duration_s

    # Re-sent every second until acknowledged; a request gets it at once.
    again, _ = collect_report(conn, 7, timeout_s=3.0)
    assert again.length_m == summary.length_m
    conn.mav.ferry_tour_report_ack_send(1, 191, 7)
    conn.mav.ferry_tour_report_request_send(1, 191, 99)
    unknown = conn.recv_match(
        type="FERRY_TOUR_SUMMARY",
        blocking=True,
        timeout=answer_wait_s(2.0),
        condition="FERRY_TOUR_SUMMARY.tour_id==99",
    )
    assert unknown is not None and unknown.node_count == 0 and unknown.flags == 0

    # A second flight of the same tour id and mission flies exactly as the first.
    assert upload(conn, items) == 0
    assert command(conn, 300) == 0  # MISSION_START
    second, nodes2 = collect_report(conn, 7)
    assert (second.length_m, nodes2[0].energy_j) == (summary.length_m, nodes[0].energy_j)
    assert proc.poll() is None
