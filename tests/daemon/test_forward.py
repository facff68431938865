"""``ferry-gcs run --forward URL``: a live view on 127.0.0.1, as QGroundControl would see it.

A pymavlink client listens where the run forwards (``udpin``, QGC's default port layout) while a
bundled-SITL run flies; it must see the vehicle's HEARTBEAT and the tour mission, and (both ways)
its own command must reach the vehicle and be answered, or (``--forward-read-only``) not.
Every wait is bounded; the SITL is started and stopped by the code under test.
"""

from __future__ import annotations

import threading
import time
from collections import Counter
from pathlib import Path
from typing import Any

import pytest
from pymavlink import mavutil

import ferry_dialect
from ferry_gcs.daemon.session import RunOptions, run_session
from ferry_gcs.daemon.sitl_process import free_udp_port
from tests.daemon.conftest import MISSION_PATH, trial_time_s
from tests.patience import patience_s

pytestmark = pytest.mark.integration

PROBE_COMMAND = 31010  # MAV_CMD_USER_1: the SITL answers UNSUPPORTED, with no side effect
VIEWER_SYSTEM = 254  # a viewer must not share ferry's 255/190 (docs/OPERATIONS.md)


class Viewer(threading.Thread):
    """Counts what arrives on the forward port; sends one probe command after a HEARTBEAT."""

    def __init__(self, port: int) -> None:
        super().__init__(daemon=True)
        ferry_dialect.install()
        self.conn: Any = mavutil.mavlink_connection(
            f"udpin:127.0.0.1:{port}",
            dialect=ferry_dialect.DIALECT,
            source_system=VIEWER_SYSTEM,
            source_component=190,
        )
        self.seen: Counter[tuple[str, int, int]] = Counter()
        self.items: list[int] = []
        self.probe_acked = False
        self.stop = threading.Event()

    def run(self) -> None:
        probed = False
        deadline = time.monotonic() + 300.0
        while not self.stop.is_set() and time.monotonic() < deadline:
            msg = self.conn.recv_match(blocking=True, timeout=0.2)
            if msg is None:
                continue
            kind = msg.get_type()
            self.seen[(kind, msg.get_srcSystem(), msg.get_srcComponent())] += 1
            if kind == "MISSION_ITEM_INT":
                self.items.append(int(msg.command))
            if kind == "COMMAND_ACK" and msg.command == PROBE_COMMAND:
                self.probe_acked = msg.target_system == VIEWER_SYSTEM
            if kind == "HEARTBEAT" and msg.get_srcComponent() == 1 and not probed:
                probed = True
                self.conn.mav.command_long_send(1, 1, PROBE_COMMAND, 0, 0, 0, 0, 0, 0, 0, 0)

    def saw_the_run(self, *, acked: bool) -> bool:
        """Has it seen what the test asserts it sees (``acked``: and its probe answered)?"""
        return (
            self.seen[("HEARTBEAT", 1, 1)] >= 1
            and self.seen[("GLOBAL_POSITION_INT", 1, 1)] >= 1
            and self.seen[("MISSION_COUNT", 1, 1)] >= 3
            and {16, 17} <= set(self.items)
            and (self.probe_acked or not acked)
        )

    def close(self) -> None:
        self.stop.set()
        self.join(timeout=5.0)
        self.conn.close()


@pytest.mark.parametrize("read_only", [False, True])
def test_a_viewer_on_the_forward_port_sees_the_vehicle_and_the_mission(
    tmp_path: Path, read_only: bool
) -> None:
    port = free_udp_port()
    viewer = Viewer(port)
    viewer.start()
    try:
        outcome = run_session(
            RunOptions(
                mission_path=MISSION_PATH,
                out=tmp_path / "run",
                algorithm="pgrl",
                trials=2,
                seed=1,
                forward=f"udpout:127.0.0.1:{port}",
                forward_read_only=read_only,
            )
        )
        # The last relayed packets may be in flight or not yet read (a busy machine): wait for
        # them, at most the patience for one more of the run's trials.
        deadline_s = time.monotonic() + patience_s(trial_time_s(outcome.trials))
        while not viewer.saw_the_run(acked=not read_only) and time.monotonic() < deadline_s:
            time.sleep(0.05)
    finally:
        viewer.close()
    assert len(outcome.trials) == 2
    assert viewer.seen[("HEARTBEAT", 1, 1)] >= 1
    assert viewer.seen[("GLOBAL_POSITION_INT", 1, 1)] >= 1
    # The read-back of each tour's upload: MISSION_COUNT and the items, from the autopilot.
    assert viewer.seen[("MISSION_COUNT", 1, 1)] >= 3
    assert 17 in viewer.items and 16 in viewer.items  # NAV_LOITER_UNLIM, NAV_WAYPOINT
    # Both ways: the viewer's command reached the vehicle and its answer came back to it.
    assert viewer.probe_acked is (not read_only)
