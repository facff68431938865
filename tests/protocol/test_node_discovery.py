"""NodeDiscovery against a scripted set of node components: complete, lossy, silent, hostile."""

from __future__ import annotations

from dataclasses import dataclass, field

import pytest

from ferry_gcs.errors import ProtocolViolation
from ferry_gcs.mavlink.machine import Timeouts
from ferry_gcs.mavlink.messages import CommandLong, FerryNodeInfo, Message
from ferry_gcs.mavlink.nodes import NodeDirectory, NodeDiscovery, NodeInfo
from protocol.peer import drop_first, pump, vmsg

IDS = ("n1", "n2", "n3", "n4", "n5")
REQ = (29.0, 29.0, 14.0, 19.0, 21.0)


def info(
    comp: int,
    node_id: str,
    index: int,
    count: int = 5,
    *,
    req: float = 10.0,
    src_system: int = 1,
    to: tuple[int, int] = (255, 190),
) -> FerryNodeInfo:
    return vmsg(
        FerryNodeInfo,
        src=(src_system, comp),
        to=to,
        node_id=node_id,
        node_index=index,
        node_count=count,
        req_bits=req,
    )  # type: ignore[return-value]


@dataclass
class Nodes:
    """Node components 25 + j answering every broadcast request (as the SITL does)."""

    ids: tuple[str, ...] = IDS
    answering: set[int] | None = None
    """Node indices that answer (None = all)."""
    requests: list[CommandLong] = field(default_factory=list)

    def handle(self, msg: Message) -> list[Message]:
        assert isinstance(msg, CommandLong)
        self.requests.append(msg)
        return [
            info(25 + j, node_id, j, len(self.ids), req=REQ[j % 5])
            for j, node_id in enumerate(self.ids)
            if self.answering is None or j in self.answering
        ]

    def on_timeout(self) -> list[Message]:
        return []


def test_one_broadcast_request_finds_every_node() -> None:
    nodes = Nodes()
    machine = NodeDiscovery()
    trace = pump(machine, nodes)
    (ask,) = trace.up
    # MAV_CMD_REQUEST_MESSAGE 512 for message 53404, to every component of system 1.
    assert (ask.target_system, ask.target_component, ask.command, ask.param1) == (
        1,
        0,
        512,
        53404.0,
    )
    result = machine.result
    assert isinstance(result, NodeDirectory) and result.complete and result.node_count == 5
    assert result.nodes == tuple(
        NodeInfo(node_id=i, component=25 + j, node_index=j, req_bits=REQ[j])
        for j, i in enumerate(IDS)
    )
    assert trace.gcs_timeouts == 0


def test_lost_answers_are_asked_again_and_duplicates_ignored() -> None:
    # The first answers of n2 and n4 are lost: one re-send, and the union of both rounds.
    drop, dropped = drop_first(lambda d, m: d == "down" and m.node_id in ("n2", "n4"), n=2)
    nodes = Nodes()
    machine = NodeDiscovery(timeouts=Timeouts(max_retries=2))
    trace = pump(machine, nodes, drop=drop)
    assert len(dropped) == 2 and trace.gcs_timeouts == 1 and len(nodes.requests) == 2
    assert [n.node_id for n in machine.result.nodes] == list(IDS)


def test_answers_in_any_order_are_sorted_by_node_index() -> None:
    machine = NodeDiscovery()
    machine.start()
    for comp, index in ((29, 4), (25, 0), (27, 2), (26, 1)):
        assert machine.on_message(info(comp, f"x{index}", index)) == []
        assert not machine.done
    machine.on_message(info(28, "x3", 3))
    assert machine.done
    assert [(n.component, n.node_index) for n in machine.result.nodes] == [
        (25, 0),
        (26, 1),
        (27, 2),
        (28, 3),
        (29, 4),
    ]


def test_silence_means_the_vehicle_does_not_speak_it_after_every_retry() -> None:
    nodes = Nodes(answering=set())
    machine = NodeDiscovery(timeouts=Timeouts(max_retries=3))
    trace = pump(machine, nodes)
    # 1 request + 3 re-sends, then the fourth silence finishes with None (positional fallback).
    assert machine.done and machine.result is None
    assert len(nodes.requests) == 4 and trace.gcs_timeouts == 4


def test_a_node_that_never_answers_leaves_a_partial_directory() -> None:
    nodes = Nodes(answering={0, 1, 3, 4})
    machine = NodeDiscovery(timeouts=Timeouts(max_retries=2))
    pump(machine, nodes)
    result = machine.result
    assert result is not None and not result.complete
    assert [n.node_id for n in result.nodes] == ["n1", "n2", "n4", "n5"]
    assert result.silent_indices() == [2] and len(nodes.requests) == 3


def test_every_new_answer_restarts_the_retry_count() -> None:
    machine = NodeDiscovery(timeouts=Timeouts(max_retries=1))
    machine.start()
    machine.on_message(info(25, "n1", 0, 3))
    assert len(machine.on_timeout()) == 1 and machine.retries == 1
    machine.on_message(info(26, "n2", 1, 3))
    assert machine.retries == 0
    assert len(machine.on_timeout()) == 1
    assert machine.on_timeout() == [] and machine.done
    assert machine.result.silent_indices() == [2]


def test_answers_from_another_system_or_for_another_gcs_are_ignored() -> None:
    machine = NodeDiscovery()
    machine.start()
    machine.on_message(info(25, "n1", 0, 1, src_system=2))
    machine.on_message(info(25, "n1", 0, 1, to=(254, 190)))
    assert not machine.done and machine.progress == 1
    machine.on_message(info(25, "n1", 0, 1, to=(0, 0)))  # broadcast counts
    assert machine.done


@pytest.mark.parametrize(
    ("answers", "match"),
    [
        ([info(25, "n1", 5, 5)], r"component 25 reported node 'n1' at index 5 of node_count 5"),
        ([info(25, "n1", 0, 0)], r"component 25 reported node 'n1' at index 0 of node_count 0"),
        ([info(25, "", 0)], r"component 25 reported an empty or unprintable node id ''"),
        ([info(25, "n\x07", 0)], r"component 25 reported an empty or unprintable node id 'n\\x07'"),
        (
            [info(25, "n1", 0), info(26, "n2", 1, 4)],
            r"component 26 \('n2'\) reported node_count 4, component 25 5",
        ),
        (
            [info(25, "n1", 0), info(25, "n3", 2)],
            r"component 25 reported node 'n1' \(index 0 of 5\), then 'n3' \(index 2 of 5\)",
        ),
        (
            [info(25, "n1", 0), info(27, "n3", 0)],
            r"components 25 \('n1'\) and 27 \('n3'\) both reported node index 0",
        ),
        ([info(1, "n1", 0)], r"component 1 \(the autopilot\) claims to be node 'n1'"),
        ([info(191, "n1", 0)], r"component 191 \(the ferry radio\) claims to be node 'n1'"),
    ],
)
def test_hostile_answers_are_protocol_violations(answers: list[FerryNodeInfo], match: str) -> None:
    machine = NodeDiscovery()
    machine.start()
    with pytest.raises(ProtocolViolation, match=r"^node discovery: " + match):
        for msg in answers:
            machine.on_message(msg)


def test_a_repeated_identical_answer_is_no_progress() -> None:
    machine = NodeDiscovery()
    machine.start()
    machine.on_message(info(25, "n1", 0, 2))
    before = machine.progress
    assert machine.on_message(info(25, "n1", 0, 2)) == []
    assert machine.progress == before and not machine.done
