"""Over real UDP against the scripted vehicle: the LOITER hold, and pipelined param pushes."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest

from ferry_gcs.mavlink.params import as_real32
from protocol.test_loopback import Session

pytestmark = pytest.mark.integration


@pytest.fixture
def session(tmp_path: Path) -> Iterator[Session]:
    s = Session(tmp_path)
    yield s
    s.close()


def test_hold_puts_the_autopilot_in_loiter(session: Session) -> None:
    session.client.wait_vehicle(5.0)
    session.client.hold()
    assert session.vehicle.seen.commands == [176]
    assert session.vehicle.mode == 12  # ArduPlane LOITER


def test_node_params_are_pipelined_and_every_one_is_echoed(session: Session) -> None:
    session.client.wait_vehicle(5.0)
    policy = {"P_TARGET": 0.4, "RT_DB": -12.5, "SIGMA": 0.05, "PHI": 2.0}
    got = session.client.push_node_params(25, policy)
    assert got == {k: as_real32(v) for k, v in policy.items()}
    assert session.vehicle.node_params == got
    assert [name for _, name, _ in session.vehicle.seen.param_sets] == list(policy)


def test_tour_id_is_set_only_after_the_other_radio_params_are_echoed(session: Session) -> None:
    session.client.wait_vehicle(5.0)
    got = session.client.push_radio_params({"TOUR_ID": 9.0, "D_MAX_M": 88.0})
    assert got == {"D_MAX_M": 88.0, "TOUR_ID": 9.0}
    radio_sets = [name for comp, name, _ in session.vehicle.seen.param_sets if comp == 191]
    assert radio_sets == ["D_MAX_M", "TOUR_ID"]
    # The TOUR_ID set left the GCS after the D_MAX_M echo arrived (tlog order, both directions).
    session.link.close()
    from ferry_gcs.mavlink.messages import ParamSet, ParamValue
    from ferry_gcs.mavlink.tlog import read_tlog

    seq = [
        (r.sent, r.msg.param_id)
        for r in read_tlog(session.tlog, types=(ParamSet, ParamValue))
        if r.msg.param_id in ("D_MAX_M", "TOUR_ID")
    ]
    assert seq.index((True, "TOUR_ID")) > seq.index((False, "D_MAX_M"))


def test_drain_reads_what_is_buffered_without_waiting(session: Session) -> None:
    import time

    session.client.wait_vehicle(5.0)
    session.link.drain()
    time.sleep(0.5)  # the scripted vehicle sends a HEARTBEAT every 0.2 s
    seen: list = []
    session.link.add_listener(seen.append)
    # No timing window (the machine may be busy): a drain that waited for packets would go on
    # to its limit (64; the vehicle sends 3 HEARTBEATs per 0.2 s), one that does not stops
    # at the first empty read, with what had been buffered.
    n = session.link.drain(limit=64)
    assert 2 <= n < 64
    assert sum(type(m).__name__ == "Heartbeat" for m in seen) >= 2
    assert session.link.drain() <= 1  # nothing left (bar a HEARTBEAT just in): returns at once
