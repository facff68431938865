"""``ferry-gcs run`` copes with ArduPlane's boot as it is, against the bundled SITL booting like
ArduPlane 4.6.2 (docs/SITL.md, "The ArduPlane personality"): on the ground (NAV_TAKEOFF first),
pre-arm checks failing for a while, MISSION_COUNT refused just after boot. The tours it flies then
are the tours it flies against a SITL that starts airborne and ready: the takeoff is not part of
any tour."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from ferry_gcs.cli import main as gcs_main
from ferry_gcs.daemon.store import REFERENCE, RunStore
from ferry_gcs.mavlink.messages import (
    CommandAck,
    CommandLong,
    Heartbeat,
    MissionItemInt,
    SysStatus,
)
from ferry_gcs.mavlink.tlog import read_tlog
from tests.daemon.conftest import MISSION_PATH

SEED = 3
TRIALS = 2
PREARM = 0x10000000


def _run(out: Path, *extra: str) -> RunStore:
    rc = gcs_main(
        [
            "run",
            str(MISSION_PATH),
            "--algorithm",
            "pgrl",
            "--trials",
            str(TRIALS),
            "--out",
            str(out),
            "--seed",
            str(SEED),
            "--quiet",
            *extra,
        ]
    )
    assert rc == 0
    return RunStore(out)


def _stable(rec: dict[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in rec.items() if k not in ("wall_s", "summary", "ended_by")}


@pytest.mark.integration
def test_a_run_from_the_ground_takes_off_waits_for_prearm_and_flies_the_same_tours(
    tmp_path: Path,
) -> None:
    airborne = _run(tmp_path / "airborne")
    ground = _run(tmp_path / "ground", "--sitl-arg=--on-ground", "--sitl-arg=--prearm-delay=4")
    # Same tours, same reports, same learning; every tour flown once (attempts == 1).
    assert [_stable(t.to_dict()) for t in ground.trials()] == [
        _stable(t.to_dict()) for t in airborne.trials()
    ]
    assert all(t.attempts == 1 for t in ground.trials())
    ref_g, ref_a = ground.read_json(REFERENCE), airborne.read_json(REFERENCE)
    assert ref_g is not None and ref_a is not None and _stable(ref_g) == _stable(ref_a)
    recs = list(
        read_tlog(
            ground.file("traffic.tlog"),
            types=(MissionItemInt, CommandLong, CommandAck, SysStatus, Heartbeat),
        )
    )
    takeoffs = [
        r for r in recs if r.sent and isinstance(r.msg, MissionItemInt) and r.msg.command == 22
    ]
    assert len(takeoffs) == 1 and takeoffs[0].msg.z == pytest.approx(3.0)  # once, to 3 m
    arms = [
        r.time_s for r in recs if r.sent and isinstance(r.msg, CommandLong) and r.msg.command == 400
    ]
    healthy = [
        r.time_s
        for r in recs
        if not r.sent
        and isinstance(r.msg, SysStatus)
        and r.msg.onboard_control_sensors_health & PREARM
    ]
    unhealthy = [
        r
        for r in recs
        if not r.sent
        and isinstance(r.msg, SysStatus)
        and not r.msg.onboard_control_sensors_health & PREARM
    ]
    assert unhealthy and arms and healthy and arms[0] >= healthy[0]  # waited for the checks
    refused = [
        r
        for r in recs
        if not r.sent
        and isinstance(r.msg, CommandAck)
        and r.msg.command == 400
        and r.msg.result != 0
    ]
    assert refused == []
    # ArduPlane's own RTL at each mission end (custom mode 11) did not abort a tour.
    assert any(
        not r.sent
        and isinstance(r.msg, Heartbeat)
        and r.msg.src_component == 1
        and r.msg.custom_mode == 11
        for r in recs
    )
