"""``ferry-sitl field`` + ``serve --no-field`` over real UDP fly the same tour as ``serve`` alone.

Lock-step (``--speedup max``): the autopilot waits for the field's FIELD_STEP after every step,
so both see the same steps; the only difference is GLOBAL_POSITION_INT's degE7/mm rounding of the
pose the field uses (about 1 cm), so length and duration are equal and the energy agrees to the
measured tolerance below. At a finite speed-up (20x) the loiter release arrives a few steps late.
"""

from __future__ import annotations

import time

import pytest
from pymavlink import mavutil

from sitl_sim.worldfile import load_world
from tests.patience import answer_wait_s
from tests.sitl.conftest import command, free_udp_port, gcs, set_param, start_sitl, stop, upload
from tests.sitl.test_serve_tour import collect_report, tour_items

pytestmark = pytest.mark.integration

PARAMS = {"P_TARGET": 0.8, "RT_DB": -12.0, "SIGMA": 0.2, "PHI": 1.0}
ENERGY_REL_TOL = 2e-3
"""Measured lock-step energy difference from degE7 rounding: see docs/SITL.md."""


def field_gcs(port: int) -> mavutil.mavfile:
    """A GCS on the field's link that has heard the radio (component 191)."""
    conn = mavutil.mavlink_connection(
        f"udpout:127.0.0.1:{port}", dialect="ferry", source_system=255, source_component=190
    )
    deadline = time.monotonic() + answer_wait_s(15.0)
    while time.monotonic() < deadline:
        conn.mav.heartbeat_send(6, 8, 0, 0, 0)
        hb = conn.recv_match(type="HEARTBEAT", blocking=True, timeout=0.5)
        if hb is not None and hb.get_srcComponent() == 191 and hb.type == 18:
            return conn
    raise AssertionError("no radio heartbeat on the field link")


def fly(ap_conn, field_conn, items: list[dict], tour_id: int):
    for name, value in PARAMS.items():
        set_param(field_conn, 25, name, value)
    assert set_param(field_conn, 191, "D_MAX_M", 120.0) == 120.0
    assert set_param(field_conn, 191, "TOUR_ID", float(tour_id)) == tour_id
    assert upload(ap_conn, items) == 0
    assert command(ap_conn, 176, 1, 10) == 0
    t0 = time.monotonic()
    assert command(ap_conn, 400, 1) == 0
    summary, nodes = collect_report(field_conn, tour_id, timeout_s=20.0)
    return summary, nodes, time.monotonic() - t0


def serve_alone(sitl, items: list[dict], tour_id: int):
    port, _ = sitl("--speedup", "max", "--seed", "11")
    conn = gcs(port)
    return fly(conn, conn, items, tour_id)


def split(world_path, items: list[dict], tour_id: int, speedup: str):
    ap_port, field_port = free_udp_port(), free_udp_port()
    procs = []
    try:
        procs.append(
            start_sitl(
                [
                    "serve",
                    str(world_path),
                    "--no-field",
                    "--speedup",
                    speedup,
                    "--link",
                    f"udpin:127.0.0.1:{ap_port}",
                ]
            )
        )
        procs.append(
            start_sitl(
                [
                    "field",
                    str(world_path),
                    "--seed",
                    "11",
                    "--autopilot",
                    f"udpout:127.0.0.1:{ap_port}",
                    "--link",
                    f"udpin:127.0.0.1:{field_port}",
                ]
            )
        )
        ap_conn = gcs(ap_port)
        field_conn = field_gcs(field_port)  # the field's first HEARTBEAT went out on connect
        result = fly(ap_conn, field_conn, items, tour_id)
        assert all(p.poll() is None for p in procs)
        return result
    finally:
        codes = [stop(p) for p in procs]
        assert codes == [0, 0]  # SIGTERM: clean exit


def test_field_lock_step_equals_serve(sitl, world_path) -> None:
    loaded = load_world(world_path)
    node = loaded.world.nodes[0]
    items = tour_items(loaded, (node.position_m[0] + 0.7, node.position_m[1] - 0.4))
    ref, ref_nodes, _ = serve_alone(sitl, items, 7)
    got, got_nodes, wall_s = split(world_path, items, 7, "max")
    energy_rel = abs(got_nodes[0].energy_j - ref_nodes[0].energy_j) / ref_nodes[0].energy_j
    print(
        f"\nlock-step field tour: {got.duration_s:.2f} s simulated in {wall_s:.2f} s wall; "
        f"length {got.length_m:.6f} vs {ref.length_m:.6f} m, energy {got_nodes[0].energy_j:.6f}"
        f" vs {ref_nodes[0].energy_j:.6f} J (rel {energy_rel:.2e})"
    )
    # The field measures the flown path (degE7 positions), the core v·t (test_companion).
    assert got.length_m == pytest.approx(ref.length_m, rel=1e-3)
    assert got.duration_s == pytest.approx(ref.duration_s, rel=1e-9)
    assert (got.flags, got.node_count, got.d_max_m) == (ref.flags, 1, 120.0) == (4, 1, 120.0)
    assert got_nodes[0].delivered_bits == ref_nodes[0].delivered_bits
    assert energy_rel < ENERGY_REL_TOL


SPEEDUP_EXTRA_STEPS = 4
"""Measured at 20x: the release reaches the autopilot 0-2 steps late (docs/SITL.md)."""


@pytest.mark.slow
def test_field_at_20x_within_release_latency(sitl, world_path) -> None:
    loaded = load_world(world_path)
    node = loaded.world.nodes[0]
    items = tour_items(loaded, (node.position_m[0] + 0.7, node.position_m[1] - 0.4))
    ref, ref_nodes, _ = serve_alone(sitl, items, 8)
    got, got_nodes, wall_s = split(world_path, items, 8, "20")
    dt_s = loaded.world.aircraft.dt_s
    extra = round((got.duration_s - ref.duration_s) / dt_s)
    energy_rel = abs(got_nodes[0].energy_j - ref_nodes[0].energy_j) / ref_nodes[0].energy_j
    print(
        f"\n20x field tour: {got.duration_s:.2f} s simulated in {wall_s:.2f} s wall, "
        f"{extra:+d} steps vs serve, energy rel {energy_rel:.2e}"
    )
    # The node's data are in when the loiter is released, so the late steps circle on without
    # transmitting: energy is the lock-step one; the path to c changes by the extra arc.
    assert 0 <= extra <= SPEEDUP_EXTRA_STEPS
    assert got.length_m == pytest.approx(got.duration_s * loaded.world.aircraft.speed_mps, rel=1e-3)
    assert energy_rel < ENERGY_REL_TOL and got.flags == 4
    # Paced at 20x it beats real time; how close it gets to 20x is a benchmark's question.
    assert wall_s < ref.duration_s
