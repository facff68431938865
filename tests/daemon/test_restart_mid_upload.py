"""A ground station restarted mid-upload still gets its mission through, over real UDP.

Against ``ferry-sitl serve`` (ArduPlane personality, started here, stopped by PID) on 127.0.0.1:
a scripted ground station uploads half a mission and vanishes, leaving the upload open. As on
ArduPlane 4.6.2 the vehicle then DENIES every download, and another peer's upload, until 8 s
after the last item it received. ``VehicleClient`` (``ferry_gcs.mavlink``) restarted with the
same ids gets through at once (its MISSION_COUNT restarts the upload); one that downloads first
is DENIED and retries (``_while_busy``, 10 s) until the vehicle has dropped the
abandoned upload, and then reads what ArduPlane's in-place store holds: the abandoned upload's
items over the rest of the mission. Another ground station's upload is DENIED likewise. The
yardstick: the same client's upload and read-back on the fresh SITL.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator

import pytest

from ferry_gcs.mavlink.codec import MissionTour, tour_to_items
from ferry_gcs.mavlink.link import MavLink
from ferry_gcs.mavlink.vehicle import VehicleClient
from sitl_sim.vehicle.personality import ARDUPLANE
from sitl_sim.worldfile import load_world
from tests.daemon.conftest import WORLD_PATH
from tests.patience import answer_wait_s, patience_s
from tests.sitl.conftest import download, free_udp_port, gcs, items, start_sitl, stop, upload

pytestmark = pytest.mark.integration

UPLOAD_TIMEOUT_S = ARDUPLANE.upload_timeout_s
"""The vehicle drops an abandoned upload this long after its last item (ArduPlane: 8 s)."""
RETRY_PAUSE_S = 1.0
"""``VehicleClient`` asks again this long after a DENIED transfer."""


def _tour(k: int) -> MissionTour:
    """A one-loiter tour in the shipped single-node world, its loiter moved by ``k`` m."""
    return MissionTour(
        origin=load_world(WORLD_PATH).origin,
        start_m=(-360.0, 0.0),
        waypoints_m=((2.0 + k, 81.0),),
        end_m=(360.0, 0.0),
        loiter_radius_m=52.0,
        altitude_m=100.0,
        acceptance_radius_m=18.0,
    )


@pytest.fixture
def sitl_port() -> Iterator[int]:
    """``ferry-sitl serve`` of the shipped single-node world on a free port, stopped by PID."""
    port = free_udp_port()
    proc = start_sitl(["serve", str(WORLD_PATH), "--link", f"udpin:127.0.0.1:{port}"])
    try:
        yield port
    finally:
        stop(proc)


def _timed(what: Callable[[], object]) -> tuple[object, float]:
    t0 = time.monotonic()
    out = what()
    return out, time.monotonic() - t0


def _abandon_half_an_upload(port: int) -> float:
    """A scripted GCS (255/190) sends COUNT 5 and items 0 and 1, then vanishes; returns the
    clock time it sent its last item (the vehicle's upload timeout runs from no earlier)."""
    conn = gcs(port)
    sent = items(5)
    conn.mav.mission_count_send(1, 1, 5, 0)
    last_s = time.monotonic()
    for seq in (0, 1):
        req = conn.recv_match(
            type="MISSION_REQUEST",
            blocking=True,
            timeout=answer_wait_s(2.0),
            condition=f"MISSION_REQUEST.seq=={seq}",
        )
        assert req is not None, f"the vehicle did not ask for item {seq}"
        conn.mav.mission_item_int_send(1, 1, **sent[seq])
        last_s = time.monotonic()
    # The vehicle asks for item 2: the upload is open and waits for us.
    req = conn.recv_match(type="MISSION_REQUEST", blocking=True, timeout=answer_wait_s(2.0))
    assert req is not None and req.seq == 2
    conn.close()
    return last_s


def _client(port: int, **ids: int) -> tuple[MavLink, VehicleClient]:
    link = MavLink(f"udpout:127.0.0.1:{port}", **ids)
    client = VehicleClient(link)
    client.wait_vehicle(answer_wait_s(10.0))
    return link, client


def test_a_gcs_restarted_mid_upload_gets_its_mission_through(sitl_port: int) -> None:
    port = sitl_port
    link, client = _client(port)
    with link:
        first = tour_to_items(_tour(0))
        _, yard_s = _timed(lambda: client.upload_mission(first, verify=True))
    bound_s = patience_s(yard_s)

    # Restarted with the same ids, it uploads (as ``ferry-gcs run`` does): at once.
    _abandon_half_an_upload(port)
    link, client = _client(port)
    with link:
        second = tour_to_items(_tour(10))
        held, took_s = _timed(lambda: client.upload_mission(second, verify=True))
    assert len(held) == len(second)  # type: ignore[arg-type]
    assert took_s <= bound_s, f"{took_s:.3f} s vs {bound_s:.3f} s allowed"

    # Restarted, it reads the mission first: DENIED until the abandoned upload is dropped.
    last_item_s = _abandon_half_an_upload(port)
    link, client = _client(port)
    with link:
        held, _ = _timed(client.download_mission)
        done_s = time.monotonic()
        # ArduPlane edits the mission in place: the abandoned upload's item 1 stays written
        # over ours (item 0 reads back as home); and the answer came only after the vehicle's
        # upload timeout.
        half = items(2)[1]
        mixed = [(half["x"], half["y"])] + [(it.x, it.y) for it in second[2:]]
        assert [(it.x, it.y) for it in held[1:]] == mixed  # type: ignore[union-attr]
        assert done_s - last_item_s >= UPLOAD_TIMEOUT_S
        assert done_s - last_item_s <= patience_s(yard_s, plus_s=UPLOAD_TIMEOUT_S + RETRY_PAUSE_S)

    # Another ground station (a plain one, system 254) while one is half open: DENIED until the
    # vehicle has dropped it, then its upload goes through.
    last_item_s = _abandon_half_an_upload(port)
    other = gcs(port, system=254)
    assert upload(other, items(2)) == 14  # MAV_MISSION_DENIED
    while (result := upload(other, items(2))) == 14:
        assert time.monotonic() - last_item_s <= patience_s(yard_s, plus_s=UPLOAD_TIMEOUT_S)
        time.sleep(RETRY_PAUSE_S)
    done_s = time.monotonic()
    assert result == 0 and len(download(other)) == 2
    assert UPLOAD_TIMEOUT_S <= done_s - last_item_s
    assert done_s - last_item_s <= patience_s(yard_s, plus_s=UPLOAD_TIMEOUT_S + RETRY_PAUSE_S)
    other.close()
