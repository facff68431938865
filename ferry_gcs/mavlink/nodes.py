"""Node discovery, sans-I/O: which node id sits behind which node component.

The GCS broadcasts MAV_CMD_REQUEST_MESSAGE(FERRY_NODE_INFO) to every component of the vehicle's
system (target component 0). Each node component answers with FERRY_NODE_INFO: its node id, its
index in the radio's node order and the node count. The machine keeps one answer per component,
re-sends the request while answers are missing, and finishes

- with every node (``NodeDirectory.complete``) as soon as ``node_count`` components answered;
- with the nodes heard so far when the retries run out after at least one answer (the caller
  names the mission nodes left without a component);
- with ``None`` when nobody answered at all: the vehicle does not speak FERRY_NODE_INFO (an older
  SITL, a radio without it) and the caller falls back to the positional mapping.

An answer that contradicts the protocol (index outside the count, two counts, an empty id, a
component changing its answer, two components claiming one index) is a ``ProtocolViolation``.
Duplicate ids are left to the caller, which knows the mission and names the node.
"""

from __future__ import annotations

from dataclasses import dataclass

from ferry_gcs.errors import ProtocolViolation
from ferry_gcs.mavlink.commands import MAV_CMD_REQUEST_MESSAGE
from ferry_gcs.mavlink.machine import GCS, Machine, Timeouts
from ferry_gcs.mavlink.messages import CommandLong, FerryNodeInfo, Message, Target

__all__ = ["FERRY_NODE_INFO_ID", "NodeDirectory", "NodeDiscovery", "NodeInfo"]

FERRY_NODE_INFO_ID = 53404
"""Message id of FERRY_NODE_INFO (ferry_dialect/ferry.xml)."""


@dataclass(frozen=True, slots=True, kw_only=True)
class NodeInfo:
    """One node component's answer."""

    node_id: str
    component: int
    """The MAVLink component that answered (where its params go)."""
    node_index: int
    """Its index in the radio's node order (SERVEk, REQj, FERRY_TOUR_NODE.node_index)."""
    req_bits: float


@dataclass(frozen=True, slots=True, kw_only=True)
class NodeDirectory:
    """What discovery found: the answers by node index, and the count they announced."""

    nodes: tuple[NodeInfo, ...]
    """Sorted by ``node_index``."""
    node_count: int

    @property
    def complete(self) -> bool:
        """Every node the radio serves answered."""
        return len(self.nodes) == self.node_count

    def silent_indices(self) -> list[int]:
        """Node indices no component answered for."""
        heard = {n.node_index for n in self.nodes}
        return [i for i in range(self.node_count) if i not in heard]


class NodeDiscovery(Machine["NodeDirectory | None"]):
    """Broadcast REQUEST_MESSAGE(FERRY_NODE_INFO) and collect one answer per node component."""

    accepts = frozenset({FerryNodeInfo})
    warn_on_timeout = False  # silence is the expected answer of a vehicle without the message

    def __init__(
        self,
        *,
        system: int = 1,
        gcs: Target = GCS,
        timeouts: Timeouts | None = None,
        reserved: dict[int, str] | None = None,
    ) -> None:
        super().__init__(
            target=Target(system=system, component=0),
            gcs=gcs,
            timeouts=timeouts,
            what="node discovery",
        )
        self.reserved = (
            {1: "the autopilot", 191: "the ferry radio"} if reserved is None else dict(reserved)
        )
        """Components that are never a node (params for a node must not land on them)."""
        self._by_component: dict[int, FerryNodeInfo] = {}
        self._count: int | None = None
        self._count_from = 0

    def start(self) -> list[Message]:
        """Send the broadcast request."""
        ask = CommandLong(
            target_system=self.target.system,
            target_component=0,
            command=MAV_CMD_REQUEST_MESSAGE,
            param1=float(FERRY_NODE_INFO_ID),
        )
        return self._send([ask], wait_s=self.timeouts.ack_s)

    def on_message(self, msg: Message) -> list[Message]:
        """Check and keep one answer; finish once ``node_count`` components answered."""
        if self.done or not isinstance(msg, FerryNodeInfo) or not self.relevant(msg):
            return []
        comp = msg.src_component
        earlier = self._by_component.get(comp)
        if earlier is not None:
            if (earlier.node_id, earlier.node_index, earlier.node_count) != (
                msg.node_id,
                msg.node_index,
                msg.node_count,
            ):
                raise self._error(
                    ProtocolViolation,
                    f"component {comp} reported node {earlier.node_id!r} "
                    f"(index {earlier.node_index} of {earlier.node_count}), then {msg.node_id!r} "
                    f"(index {msg.node_index} of {msg.node_count})",
                )
            return []  # the answer to a re-sent request
        self._check(msg)
        self._by_component[comp] = msg
        self._advance()
        if len(self._by_component) == self._count:
            return self._finish(self._directory())
        return []

    def _check(self, msg: FerryNodeInfo) -> None:
        comp = msg.src_component
        if comp in self.reserved:
            raise self._error(
                ProtocolViolation,
                f"component {comp} ({self.reserved[comp]}) claims to be node {msg.node_id!r}",
            )
        if not msg.node_id.strip() or not msg.node_id.isprintable():
            raise self._error(
                ProtocolViolation,
                f"component {comp} reported an empty or unprintable node id {msg.node_id!r}",
            )
        if not 0 <= msg.node_index < msg.node_count:
            raise self._error(
                ProtocolViolation,
                f"component {comp} reported node "
                f"{msg.node_id!r} at index {msg.node_index} of "
                f"node_count {msg.node_count}",
            )
        if self._count is None:
            self._count, self._count_from = msg.node_count, comp
        elif msg.node_count != self._count:
            raise self._error(
                ProtocolViolation,
                f"component {comp} ({msg.node_id!r}) reported "
                f"node_count {msg.node_count}, component "
                f"{self._count_from} {self._count}",
            )
        for other, info in self._by_component.items():
            if info.node_index == msg.node_index:
                raise self._error(
                    ProtocolViolation,
                    f"components {other} ({info.node_id!r}) "
                    f"and {comp} ({msg.node_id!r}) both reported node "
                    f"index {msg.node_index}",
                )

    def on_timeout(self) -> list[Message]:
        """Re-send the request; once the retries are spent, finish with what was heard."""
        if self.done:
            return []
        if self._count_retry() > self.timeouts.max_retries:
            return self._finish(self._directory() if self._by_component else None)
        return self.resend

    def _directory(self) -> NodeDirectory:
        nodes = sorted(
            (
                NodeInfo(
                    node_id=m.node_id,
                    component=c,
                    node_index=m.node_index,
                    req_bits=float(m.req_bits),
                )
                for c, m in self._by_component.items()
            ),
            key=lambda n: n.node_index,
        )
        return NodeDirectory(nodes=tuple(nodes), node_count=int(self._count or 0))
