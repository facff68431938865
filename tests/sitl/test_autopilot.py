"""Autopilot commands and modes, sans-I/O (no sockets), on a paper-scale world."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from sitl_sim.core.problems import generate_problem
from sitl_sim.vehicle.geo import Origin
from sitl_sim.vehicle.server import Vehicle

GCS = (255, 190)


def cmd(command: int, *p: float) -> SimpleNamespace:
    ps = [*p, 0, 0, 0, 0, 0, 0, 0][:7]
    ns = SimpleNamespace(
        target_system=1,
        target_component=1,
        command=command,
        **{f"param{i + 1}": float(v) for i, v in enumerate(ps)},
    )
    ns.get_type = lambda: "COMMAND_LONG"
    ns.get_srcSystem = lambda: GCS[0]
    ns.get_srcComponent = lambda: GCS[1]
    return ns


def ack(out: list) -> int:
    return next(o.fields["result"] for o in out if o.name == "command_ack")


def test_modes_arm_and_unknown_commands() -> None:
    world = generate_problem("single-node", rng=np.random.default_rng(1)).world
    v = Vehicle(
        world, Origin(lat_deg=40.13, lon_deg=-105.24, alt_m=1690.0), seed=0, clock=lambda: 0.0
    )
    ap = v.autopilot
    assert ack(v.on_message(cmd(31010))) == 3  # unknown: UNSUPPORTED
    assert ack(v.on_message(cmd(176, 1, 99))) == 2  # unknown mode: DENIED
    assert ack(v.on_message(cmd(176, 1, 11))) == 0 and ap.mode == 11
    assert (
        ack(v.on_message(cmd(400, 1))) == 0
        and ap.armed
        and ap.heartbeat().fields["base_mode"] & 128
    )
    x0 = ap.pose.x_m
    for _ in range(40):  # RTL: 10 s at 1 m/s toward home from a = (-20, 0)
        v.step()
    assert abs(ap.pose.x_m - x0) > 8.0 and abs(ap.time_s - 10.0) < 1e-9
    assert ack(v.on_message(cmd(300))) == 2  # MISSION_START with no mission: DENIED
    assert ack(v.on_message(cmd(400, 0))) == 0 and not ap.armed
    t = ap.time_s
    v.step()
    assert ap.time_s == t  # disarmed: time stands still
