"""``ferry-sitl field`` follows a PX4 autopilot (``serve --no-field --autopilot px4``) as it follows
ArduPlane: same tour report over real UDP, lock-step. And the companion's flavour handling
sans-I/O: PX4's AUTO.MISSION word, tour from seq 0, release seq one lower on the wire.

The PX4 mission is the ArduPilot one without its home item, renumbered from 0; AUTO is
DO_SET_MODE main 4 / sub 4 (PX4 px4_custom_mode.h). Both pairs fly the same internal mission,
so the reports are equal to the last bit (same steps, same degE7 poses, same draws).
"""

from __future__ import annotations

import pytest
from pymavlink.dialects.v20 import common as mavlink2

from sitl_sim.vehicle.companion import AUTOPILOT, FieldCompanion, flavour_of
from sitl_sim.vehicle.personality import ARDUPLANE, PX4
from sitl_sim.worldfile import load_world
from tests.sitl.conftest import command, free_udp_port, gcs, set_param, start_sitl, stop, upload
from tests.sitl.test_field_mode import PARAMS, field_gcs
from tests.sitl.test_serve_tour import collect_report, tour_items

PX4_AUTO_MISSION = 4 * 2**16 + 4 * 2**24  # main 4 << 16 | sub 4 << 24 = 262144 + 67108864
PX4_AUTO_LOITER = 4 * 2**16 + 3 * 2**24  # sub LOITER 3: 262144 + 50331648 = 50593792
_ARMED = 128


def _px4_items(items: list[dict]) -> list[dict]:
    """What a PX4 GCS uploads: no home item, seqs from 0."""
    return [{**it, "seq": k} for k, it in enumerate(items[1:])]


def _mav() -> mavlink2.MAVLink:
    return mavlink2.MAVLink(None, srcSystem=AUTOPILOT[0], srcComponent=AUTOPILOT[1])


def _from_ap(mav: mavlink2.MAVLink, m: mavlink2.MAVLink_message) -> mavlink2.MAVLink_message:
    """Round-trip through bytes so the message carries the autopilot's source ids."""
    return mav.parse_char(m.pack(mav))


def _heartbeat(autopilot: int, custom_mode: int) -> mavlink2.MAVLink_message:
    return mavlink2.MAVLink_heartbeat_message(1, autopilot, _ARMED | 1, custom_mode, 4, 3)


class _Clock:
    def __init__(self) -> None:
        self.now_s = 0.0

    def __call__(self) -> float:
        return self.now_s


def _companion(world_path) -> FieldCompanion:
    loaded = load_world(world_path)
    return FieldCompanion(loaded.world, loaded.origin, seed=0, clock=_Clock())


def test_flavour_from_heartbeat_autopilot_field() -> None:
    assert flavour_of(12, ARDUPLANE) is PX4
    assert flavour_of(3, PX4) is ARDUPLANE
    assert flavour_of(0, PX4) is PX4  # MAV_AUTOPILOT_GENERIC says nothing: keep what we had


@pytest.mark.parametrize(
    ("autopilot", "auto_word", "offset"), [(3, 10, 0), (12, PX4_AUTO_MISSION, 1)]
)
def test_auto_mode_and_release_seq_follow_the_flavour(
    world_path, autopilot, auto_word, offset
) -> None:
    c, mav = _companion(world_path), _mav()
    c.on_autopilot(_from_ap(mav, _heartbeat(autopilot, auto_word)))
    assert c._armed_auto  # AUTO (ArduPlane 10) / AUTO.MISSION (PX4 word) armed
    assert c.release.seq_offset == offset
    # The tour's a is internal seq 1: ArduPlane wire seq 1, PX4 wire seq 0.
    c.on_autopilot(_from_ap(mav, mavlink2.MAVLink_mission_current_message(1 - offset, 4)))
    assert c._seq == 1 and c._start is not None
    # Releasing internal loiter 2 -> c (3) goes out as wire seq 3 (ArduPlane) / 2 (PX4).
    sent = c.release.start(3).autopilot[0]
    assert sent.fields["param1"] == 3.0 - offset
    c.on_autopilot(_from_ap(mav, _heartbeat(autopilot, PX4_AUTO_LOITER if offset else 12)))
    assert not c._armed_auto  # LOITER is not AUTO in either flavour


def _fly_split(
    world_path, items: list[dict], auto: tuple[float, ...], tour_id: int, personality: list[str]
):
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
                    "max",
                    *personality,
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
        ap_conn, field_conn = gcs(ap_port), field_gcs(field_port)
        for name, value in PARAMS.items():
            set_param(field_conn, 25, name, value)
        assert set_param(field_conn, 191, "D_MAX_M", 120.0) == 120.0
        assert set_param(field_conn, 191, "TOUR_ID", float(tour_id)) == tour_id
        assert upload(ap_conn, items) == 0
        assert command(ap_conn, 176, 1, *auto) == 0
        assert command(ap_conn, 400, 1) == 0
        result = collect_report(field_conn, tour_id, timeout_s=20.0)
        assert all(p.poll() is None for p in procs)
        return result
    finally:
        codes = [stop(p) for p in procs]
        assert codes == [0, 0]  # SIGTERM: clean exit


@pytest.mark.integration
def test_field_follows_px4_with_the_ardupilot_report(world_path) -> None:
    loaded = load_world(world_path)
    node = loaded.world.nodes[0]
    items = tour_items(loaded, (node.position_m[0] + 0.7, node.position_m[1] - 0.4))
    ref, ref_nodes = _fly_split(world_path, items, (10,), 9, [])
    got, got_nodes = _fly_split(world_path, _px4_items(items), (4, 4), 9, ["--autopilot", "px4"])
    print(
        f"\nPX4 field tour: {got.duration_s:.2f} s, {got.length_m:.3f} m, energy "
        f"{got_nodes[0].energy_j:.6f} J vs ArduPlane {ref_nodes[0].energy_j:.6f} J"
    )
    assert (got.flags, got.node_count, got.d_max_m) == (ref.flags, 1, 120.0) == (4, 1, 120.0)
    assert got.length_m == pytest.approx(ref.length_m, rel=1e-12)
    assert got.duration_s == pytest.approx(ref.duration_s, rel=1e-12)
    assert got_nodes[0].delivered_bits == ref_nodes[0].delivered_bits
    # ArduPlane stores the loiter radius in whole metres (the SITL then flies r), PX4 keeps
    # param3's float32 of r: the loiter approach differs by that rounding (measured 2.7e-12).
    assert got_nodes[0].energy_j == pytest.approx(ref_nodes[0].energy_j, rel=1e-9)
