"""``ferry-sitl field``'s run loop: the companion between the autopilot link and the GCS link."""

from __future__ import annotations

import select
import time
from collections.abc import Callable

from sitl_sim.vehicle.companion import FieldCompanion, Sends
from sitl_sim.vehicle.link import Link

__all__ = ["run_field"]

_IDLE_WAIT_S = 0.01
"""Longest block on the sockets [s wall]: heartbeats and retries are checked at least this often."""


def _send(sends: Sends, autopilot: Link, gcs: Link) -> None:
    autopilot.send_all(sends.autopilot)
    gcs.send_all(sends.gcs)


def _wait(links: tuple[Link, ...], timeout_s: float) -> None:
    fds = [fd for fd in (getattr(link.conn, "fd", None) for link in links) if fd is not None]
    if fds:
        select.select(fds, [], [], timeout_s)
    else:  # serial/tcp wrappers without a selectable fd: poll
        time.sleep(timeout_s)


def run_field(
    companion: FieldCompanion, autopilot: Link, gcs: Link, *, stop: Callable[[], bool]
) -> None:
    """Serve both links until ``stop()``; autopilot traffic first, so a step ack is never late."""
    _send(companion.connect(), autopilot, gcs)
    while not stop():
        for msg in autopilot.receive():
            _send(companion.on_autopilot(msg), autopilot, gcs)
        for msg in gcs.receive():
            gcs.send_all(companion.on_gcs(msg))
        _send(companion.poll(), autopilot, gcs)
        _wait((autopilot, gcs), _IDLE_WAIT_S)
