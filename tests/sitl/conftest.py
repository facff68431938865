"""Fixtures for the SITL tests: a generated world, a ``ferry-sitl`` subprocess on a free loopback
port (killed by PID), and a plain pymavlink ground station (system 255, component 190)."""

from __future__ import annotations

import os
import select
import socket
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import ferry_dialect

ferry_dialect.install()
from pymavlink import mavutil  # noqa: E402

from sitl_sim.commands.generate import write_problem  # noqa: E402
from sitl_sim.core.problems import generate_problem  # noqa: E402
from tests.patience import STARTS_S, answer_wait_s  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@pytest.fixture(scope="session")
def world_path(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("world")
    problem = generate_problem("single-node", rng=np.random.default_rng(3))
    world, _ = write_problem(problem, out, preset="single-node", seed=3)
    return world


def start_sitl(args: list[str], *, ready_s: float = 180.0) -> subprocess.Popen[str]:
    """Start ``python -m sitl_sim ARGS`` and wait for its readiness line on stderr.

    The bound is generous (a loaded machine takes tens of seconds to import numpy and
    pymavlink); a child that exits first fails at once with what it said.
    """
    proc = subprocess.Popen(
        [sys.executable, "-m", "sitl_sim", *args],
        cwd=ROOT,
        stderr=subprocess.PIPE,
        stdout=subprocess.DEVNULL,
        text=True,
        env={**os.environ, "PYTHONUNBUFFERED": "1"},
    )
    assert proc.stderr is not None
    start_s = time.monotonic()
    deadline = start_s + ready_s
    said: list[str] = []
    while time.monotonic() < deadline:
        ready, _, _ = select.select([proc.stderr], [], [], deadline - time.monotonic())
        line = proc.stderr.readline() if ready else ""
        if "listening on " in line:
            STARTS_S.append(time.monotonic() - start_s)  # the yardstick of answer_wait_s
            return proc
        if ready and not line:  # EOF: the child exited
            break
        said.append(line)
    proc.kill()
    proc.wait(5)
    rc = proc.returncode
    raise AssertionError(f"sitl not ready within {ready_s:.0f} s (exit {rc}): {said!r}")


def stop(proc: subprocess.Popen[str]) -> int:
    """SIGTERM, then kill if it does not exit; returns the exit code."""
    if proc.poll() is None:
        proc.terminate()
        try:
            return proc.wait(5)
        except subprocess.TimeoutExpired:
            proc.kill()
    return proc.wait(5)


@pytest.fixture
def sitl(world_path: Path) -> Iterator[Callable[..., tuple[int, subprocess.Popen[str]]]]:
    """Factory: ``sitl(*extra_args)`` -> (port, process); every process is stopped by PID."""
    procs: list[subprocess.Popen[str]] = []

    def make(
        *extra: str, subcommand: str = "serve", world: Path | None = None
    ) -> tuple[int, subprocess.Popen[str]]:
        port = free_udp_port()
        proc = start_sitl(
            [subcommand, str(world or world_path), "--link", f"udpin:127.0.0.1:{port}", *extra]
        )
        procs.append(proc)
        return port, proc

    try:
        yield make
    finally:
        for proc in procs:
            stop(proc)


def gcs(port: int, *, system: int = 255, component: int = 190) -> mavutil.mavfile:
    """A pymavlink ground station that has introduced itself and heard the autopilot."""
    conn = mavutil.mavlink_connection(
        f"udpout:127.0.0.1:{port}",
        dialect="ferry",
        source_system=system,
        source_component=component,
    )
    deadline = time.monotonic() + answer_wait_s(10.0)
    while time.monotonic() < deadline:
        conn.mav.heartbeat_send(6, 8, 0, 0, 0)
        hb = conn.recv_match(type="HEARTBEAT", blocking=True, timeout=0.5)
        if hb is not None and hb.get_srcComponent() == 1:
            return conn
    raise AssertionError("no autopilot heartbeat")


def items(n: int, **bad: object) -> list[dict]:
    """``n`` NAV_WAYPOINTs 3 m up near the shipped missions' origin (mission_item_int_send
    kwargs); ``bad`` overrides fields of the last one."""
    out = [
        dict(
            seq=s,
            frame=6,
            command=16,
            current=0,
            autocontinue=1,
            param1=0.0,
            param2=0.0,
            param3=0.0,
            param4=0.0,
            x=401300000 + 10 * s,
            y=-1052400000 - 10 * s,
            z=3.0,
            mission_type=0,
        )
        for s in range(n)
    ]
    out[-1].update(bad)
    return out


def upload(conn: mavutil.mavfile, items: list[dict], *, timeout_s: float = 30.0) -> int:
    """Upload ``items`` (mission_item_int_send kwargs); return the MISSION_ACK type. Waits at
    most ``answer_wait_s(timeout_s)``."""
    conn.mav.mission_count_send(1, 1, len(items), 0)
    deadline = time.monotonic() + answer_wait_s(timeout_s)
    last_heard = time.monotonic()
    while time.monotonic() < deadline:
        msg = conn.recv_match(
            type=["MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK"],
            blocking=True,
            timeout=0.3,
        )
        if msg is None:
            if time.monotonic() - last_heard > 1.5:  # the spec's 1500 ms: COUNT was lost
                conn.mav.mission_count_send(1, 1, len(items), 0)
                last_heard = time.monotonic()
            continue
        if msg.target_system not in (0, conn.mav.srcSystem) or msg.mission_type != 0:
            continue  # addressed to another peer (e.g. one a fuzzed frame forged), or a fence/rally
        last_heard = time.monotonic()
        if msg.get_type() == "MISSION_ACK":
            return int(msg.type)
        if msg.seq < len(items):  # a stale request of an earlier transfer is not ours
            conn.mav.mission_item_int_send(1, 1, **items[msg.seq])
    raise AssertionError("upload timed out")


def download(conn: mavutil.mavfile, *, timeout_s: float = 20.0) -> list:
    """Download the mission (GCS-driven, re-requesting on 0.25 s of silence); only answers
    addressed to us count (not those to a peer that a fuzzed frame forged). Waits at most
    ``answer_wait_s(timeout_s)``."""
    deadline = time.monotonic() + answer_wait_s(timeout_s)

    def ours(msg: Any) -> bool:
        return msg is not None and msg.target_system == conn.mav.srcSystem and msg.mission_type == 0

    count = None
    while count is None and time.monotonic() < deadline:
        conn.mav.mission_request_list_send(1, 1, 0)
        msg = conn.recv_match(type="MISSION_COUNT", blocking=True, timeout=0.25)
        count = msg.count if ours(msg) else None
    items: list = []
    while count is not None and len(items) < count and time.monotonic() < deadline:
        conn.mav.mission_request_int_send(1, 1, len(items), 0)
        msg = conn.recv_match(type="MISSION_ITEM_INT", blocking=True, timeout=0.25)
        if ours(msg) and msg.seq == len(items):
            items.append(msg)
    assert count is not None and len(items) == count, "download timed out"
    conn.mav.mission_ack_send(1, 1, 0, 0)
    return items


def set_param(conn: mavutil.mavfile, component: int, name: str, value: float) -> float:
    """PARAM_SET (again every 0.5 s) until the echo arrives; returns the echoed value."""
    end_s = time.monotonic() + answer_wait_s(10.0)
    while time.monotonic() < end_s:
        conn.mav.param_set_send(1, component, name.encode(), value, 9)
        deadline = time.monotonic() + 0.5
        while time.monotonic() < deadline:
            msg = conn.recv_match(type="PARAM_VALUE", blocking=True, timeout=0.2)
            if msg is not None and msg.param_id == name and msg.get_srcComponent() == component:
                return float(msg.param_value)
    raise AssertionError(f"no echo for {name}")


def command(conn: mavutil.mavfile, cmd: int, *params: float, timeout_s: float = 3.0) -> int:
    """COMMAND_LONG to the autopilot; returns the COMMAND_ACK result. ``timeout_s``: the
    window, to which the wait adds the patience of ``answer_wait_s``. Sent again only after
    ``answer_wait_s(0.5)`` of silence: a MISSION_START sent again aborts and restarts the tour
    it started, so never before a busy vehicle could have answered the first."""
    p = [*params, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0][:7]
    deadline = time.monotonic() + answer_wait_s(timeout_s)
    while time.monotonic() < deadline:
        conn.mav.command_long_send(1, 1, cmd, 0, *p)
        until = min(deadline, time.monotonic() + answer_wait_s(0.5))
        while (left_s := until - time.monotonic()) > 0:
            msg = conn.recv_match(type="COMMAND_ACK", blocking=True, timeout=left_s)
            if msg is not None and msg.command == cmd:
                return int(msg.result)
    raise AssertionError(f"no ack for command {cmd}")
