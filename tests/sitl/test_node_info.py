"""Every node component says who it is: REQUEST_MESSAGE(FERRY_NODE_INFO) -> ACK + FERRY_NODE_INFO.

Sans-I/O for ``serve``'s vehicle and ``field``'s companion (both route through
``FerryRadio.on_node_message``), then over real UDP against both processes.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest

from sitl_sim.core.problems import generate_problem
from sitl_sim.vehicle.companion import FieldCompanion
from sitl_sim.vehicle.server import Vehicle
from sitl_sim.worldfile import load_world
from tests.patience import answer_wait_s
from tests.sitl.conftest import free_udp_port, gcs, start_sitl, stop
from tests.sitl.test_companion import GCS, ORIGIN, Clock, msg
from tests.sitl.test_field_mode import field_gcs

NODE_INFO = 53404
ROOT = Path(__file__).resolve().parents[2]
FIVE_NODE_WORLD = ROOT / "missions" / "five_node" / "world.yaml"


@pytest.fixture(scope="module")
def world():
    problem = generate_problem("five-node", rng=np.random.default_rng(4))
    return problem.world


def _request(component: int, message_id: int = NODE_INFO, command: int = 512):
    return msg(
        "COMMAND_LONG",
        GCS,
        target_system=1,
        target_component=component,
        command=command,
        confirmation=0,
        param1=float(message_id),
        param2=0.0,
        param3=0.0,
        param4=0.0,
        param5=0.0,
        param6=0.0,
        param7=0.0,
    )


def _infos(out) -> list[tuple[int, str, int, int, float]]:
    return [
        (
            o.component,
            o.fields["node_id"].decode(),
            o.fields["node_index"],
            o.fields["node_count"],
            o.fields["req_bits"],
        )
        for o in out
        if o.name == "ferry_node_info"
    ]


def _expected(world) -> list[tuple[int, str, int, int, float]]:
    return [(25 + j, n.id, j, 5, n.req_bits) for j, n in enumerate(world.nodes)]


def test_serve_nodes_answer_a_broadcast_request_with_their_world_ids(world) -> None:
    vehicle = Vehicle(world, ORIGIN, seed=1, clock=Clock())
    out = vehicle.on_message(_request(0))
    assert _infos(out) == _expected(world)
    acks = {o.component: o.fields["result"] for o in out if o.name == "command_ack"}
    # Each node ACCEPTED, addressed back to the GCS; the autopilot has no such stream (DENIED 2).
    assert acks == {1: 2, 25: 0, 26: 0, 27: 0, 28: 0, 29: 0}
    assert all(
        o.fields["target_system"] == 255 and o.fields["target_component"] == 190
        for o in out
        if o.name in ("command_ack", "ferry_node_info")
    )


def test_a_request_to_one_node_gets_only_that_node(world) -> None:
    vehicle = Vehicle(world, ORIGIN, seed=1, clock=Clock())
    out = vehicle.on_message(_request(27))
    assert _infos(out) == [_expected(world)[2]]
    assert [(o.component, o.fields["result"]) for o in out if o.name == "command_ack"] == [(27, 0)]


def test_other_commands_unsupported_when_addressed_silent_when_broadcast(world) -> None:
    vehicle = Vehicle(world, ORIGIN, seed=1, clock=Clock())
    direct = vehicle.on_message(_request(26, message_id=148))
    assert [(o.component, o.fields["result"]) for o in direct] == [(26, 3)]
    # Broadcast ARM: only the autopilot answers (no five UNSUPPORTED ACKs from the nodes).
    out = vehicle.on_message(_request(0, message_id=1, command=400))
    assert {o.component for o in out if o.name == "command_ack"} == {1}


def test_field_companion_nodes_answer_the_same(world) -> None:
    companion = FieldCompanion(world, ORIGIN, seed=1, clock=Clock())
    out = companion.on_gcs(_request(0))
    assert _infos(out) == _expected(world)


def _collect_infos(conn, *, timeout_s: float = 5.0) -> dict[int, tuple[str, int, int]]:
    """Broadcast the request (again every 0.5 s) until all five nodes answered."""
    got: dict[int, tuple[str, int, int]] = {}
    deadline = time.monotonic() + answer_wait_s(timeout_s)
    while time.monotonic() < deadline and len(got) < 5:
        conn.mav.command_long_send(1, 0, 512, 0, NODE_INFO, 0, 0, 0, 0, 0, 0)
        end = time.monotonic() + 0.5
        while time.monotonic() < end and len(got) < 5:
            m = conn.recv_match(type="FERRY_NODE_INFO", blocking=True, timeout=0.1)
            if m is not None:
                got[m.get_srcComponent()] = (m.node_id, m.node_index, m.node_count)
    return got


@pytest.mark.integration
def test_serve_and_field_over_udp_report_the_world_ids() -> None:
    ids = [n.id for n in load_world(FIVE_NODE_WORLD).world.nodes]
    want = {25 + j: (node_id, j, 5) for j, node_id in enumerate(ids)}
    serve_port, ap_port, field_port = free_udp_port(), free_udp_port(), free_udp_port()
    procs = []
    try:
        procs.append(
            start_sitl(["serve", str(FIVE_NODE_WORLD), "--link", f"udpin:127.0.0.1:{serve_port}"])
        )
        assert _collect_infos(gcs(serve_port)) == want
        procs.append(
            start_sitl(
                [
                    "serve",
                    str(FIVE_NODE_WORLD),
                    "--no-field",
                    "--link",
                    f"udpin:127.0.0.1:{ap_port}",
                ]
            )
        )
        procs.append(
            start_sitl(
                [
                    "field",
                    str(FIVE_NODE_WORLD),
                    "--autopilot",
                    f"udpout:127.0.0.1:{ap_port}",
                    "--link",
                    f"udpin:127.0.0.1:{field_port}",
                ]
            )
        )
        assert _collect_infos(field_gcs(field_port)) == want
    finally:
        assert [stop(p) for p in procs] == [0] * len(procs)
