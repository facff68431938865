"""``ferry-gcs run`` over real UDP against the bundled SITL's PX4 personality learns exactly what
it learns against the ArduPlane one; ``--baud`` reaches ``mavutil.mavlink_connection``."""

from __future__ import annotations

import argparse
import os
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from ferry_gcs.cli import main as gcs_main
from ferry_gcs.daemon.store import REFERENCE, RunStore
from ferry_gcs.mavlink.messages import CommandLong, Heartbeat, MissionCount, MissionItemReached
from ferry_gcs.mavlink.tlog import read_tlog
from tests.daemon.conftest import MISSION_PATH

SEED = 5
TRIALS = 4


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
    return {k: v for k, v in rec.items() if k not in ("wall_s", "attempts", "summary", "ended_by")}


@pytest.mark.integration
def test_px4_personality_gives_the_same_reports_and_learning(tmp_path: Path) -> None:
    ardu = _run(tmp_path / "ardupilot")
    px4 = _run(tmp_path / "px4", "--sitl-arg=--autopilot=px4")
    a, p = ardu.trials(), px4.trials()
    assert len(a) == len(p) == TRIALS
    # Everything but wall times: the setup (canonical items), params, reports, rewards, θ.
    assert [_stable(t.to_dict()) for t in p] == [_stable(t.to_dict()) for t in a]
    ref_a, ref_p = ardu.read_json(REFERENCE), px4.read_json(REFERENCE)
    assert ref_a is not None and ref_p is not None
    assert _stable(ref_p) == _stable(ref_a)  # the Reference tour (and so d_max) too
    # ... and it really was PX4 on the wire: heartbeat, mission without home, PX4 modes.
    recs = list(
        read_tlog(
            px4.file("traffic.tlog"),
            types=(Heartbeat, MissionCount, CommandLong, MissionItemReached),
        )
    )
    hb = next(
        r.msg
        for r in recs
        if isinstance(r.msg, Heartbeat) and not r.sent and r.msg.src_component == 1
    )
    assert hb.autopilot == 12
    counts = {r.msg.count for r in recs if r.sent and isinstance(r.msg, MissionCount)}
    assert counts == {3}  # single node: a, one loiter, c (ArduPilot: 4 with home)
    modes = {
        (r.msg.param2, r.msg.param3)
        for r in recs
        if r.sent and isinstance(r.msg, CommandLong) and r.msg.command == 176
    }
    assert modes == {(4.0, 3.0), (4.0, 4.0)}  # AUTO.LOITER hold, AUTO.MISSION start
    reached = {r.msg.seq for r in recs if isinstance(r.msg, MissionItemReached)}
    assert reached == {0, 1, 2}


class _Stop(Exception):
    """Raised by the fake mavlink_connection once it has seen its arguments."""


@pytest.fixture
def serial_paths() -> Iterator[list[str]]:
    """Two real serial-like devices (pseudo-terminals under /dev/pts): the CLIs check that a
    serial device exists before they connect, and these tests fake only the connection."""
    fds = [os.openpty() for _ in range(2)]
    try:
        yield [os.ttyname(follower) for _, follower in fds]
    finally:
        for pair in fds:
            for fd in pair:
                os.close(fd)


@pytest.mark.parametrize("argv, want", [([], 57600), (["--baud", "921600"], 921600)])
def test_baud_reaches_mavlink_connection(
    monkeypatch: pytest.MonkeyPatch,
    tmp_path: Path,
    serial_paths: list[str],
    argv: list[str],
    want: int,
) -> None:
    from pymavlink import mavutil

    device = serial_paths[0]

    seen: list[dict[str, Any]] = []

    def fake(url: str, **kw: Any) -> Any:
        seen.append({"url": url, **kw})
        raise _Stop

    monkeypatch.setattr(mavutil, "mavlink_connection", fake)
    with pytest.raises(_Stop):
        gcs_main(["mission", "download", str(MISSION_PATH), "--connect", device, *argv])
    with pytest.raises(_Stop):
        gcs_main(
            [
                "run",
                str(MISSION_PATH),
                "--algorithm",
                "pgrl",
                "--trials",
                "1",
                "--out",
                str(tmp_path / "run"),
                "--connect",
                device,
                "--quiet",
                *argv,
            ]
        )
    assert [(s["url"], s["baud"]) for s in seen] == [(device, want)] * 2


def test_bad_baud_is_a_usage_error(capsys: pytest.CaptureFixture[str]) -> None:
    assert (
        gcs_main(
            ["mission", "download", str(MISSION_PATH), "--connect", "/dev/ttyUSB0", "--baud", "0"]
        )
        == 2
    )
    assert "--baud: expected a positive rate, got 0" in capsys.readouterr().err


def test_sitl_serve_passes_baud(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    from sitl_sim.commands import serve
    from sitl_sim.vehicle import link as sitl_link

    seen: list[dict[str, Any]] = []

    def fake(url: str, **kw: Any) -> Any:
        seen.append({"url": url, **kw})
        raise _Stop

    monkeypatch.setattr(sitl_link.mavutil, "mavlink_connection", fake)
    parser = argparse.ArgumentParser()
    serve.add_arguments(parser)
    world = MISSION_PATH.parent / "world.yaml"
    for argv, want in (([], 57600), (["--baud", "115200"], 115200)):
        args = parser.parse_args([str(world), "--link", "/dev/ttyS0", *argv])
        with pytest.raises(_Stop):
            serve.main(args)
        assert (seen[-1]["url"], seen[-1]["baud"]) == ("/dev/ttyS0", want)


def test_sitl_field_passes_baud_to_both_links(
    monkeypatch: pytest.MonkeyPatch, serial_paths: list[str]
) -> None:
    from sitl_sim.commands import field
    from sitl_sim.vehicle import link as sitl_link

    seen: list[dict[str, Any]] = []

    def fake(url: str, **kw: Any) -> Any:
        seen.append({"url": url, **kw})
        if len(seen) == 2:
            raise _Stop
        return _FakeConn()

    class _FakeConn:
        def close(self) -> None:
            pass

    monkeypatch.setattr(sitl_link.mavutil, "mavlink_connection", fake)
    parser = argparse.ArgumentParser()
    field.add_arguments(parser)
    world = MISSION_PATH.parent / "world.yaml"
    autopilot, link = serial_paths
    args = parser.parse_args(
        [str(world), "--autopilot", autopilot, "--link", link, "--baud", "921600"]
    )
    with pytest.raises(_Stop):
        field.main(args)
    assert [(s["url"], s["baud"]) for s in seen] == [(autopilot, 921600), (link, 921600)]
