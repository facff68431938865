"""Sans-I/O mission protocol: upload, download, clear and set-current (docs/PROTOCOL.md §4).

No I/O, no clock: each machine has ``start() -> list[Message]``, ``on_message(msg)``,
``on_timeout()``, ``done``, ``result``, ``timeout_s`` (see ``machine.Machine``). Messages from
other systems/components, for other GCSs or of another ``mission_type`` are ignored.

Upload is driven by the vehicle: the GCS answers each MISSION_REQUEST_INT (or the legacy
MISSION_REQUEST, answered the same way, per spec) with the requested item, so duplicate and
out-of-order requests are answered correctly; a timeout re-sends the last message sent.
MISSION_ACK INVALID_SEQUENCE is not final (ArduPilot NACKs a stray item and goes on); every other
error ACK raises ``MissionRejected``, but MISSION_ERROR where it can be stale or ambiguous: when
the final ACK was lost and the GCS's timeout re-sent the last item, ArduPlane (no longer
receiving) answers it ERROR whether or not it took the mission, so that ERROR ends the upload
``confirmed = False`` (the caller reads the mission back to learn which); an ERROR before the
upload has sent an item, or during a download, answers an earlier upload's duplicate item and is
ignored (a real one repeats until the retries run out). Download is driven by the GCS: it
requests the lowest missing seq, re-requests on the 250 ms item timeout and ACKs when it has
every item.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace
from typing import ClassVar, TypeVar

from ferry_gcs.errors import MissionRejected, ProtocolViolation
from ferry_gcs.mavlink.commands import MAV_CMD_DO_SET_MISSION_CURRENT, CommandTransaction
from ferry_gcs.mavlink.machine import GCS, Machine, Timeouts
from ferry_gcs.mavlink.messages import (
    CommandAck,
    Message,
    MissionAck,
    MissionClearAll,
    MissionCount,
    MissionCurrent,
    MissionItemInt,
    MissionRequest,
    MissionRequestInt,
    MissionRequestList,
    Target,
)

__all__ = [
    "MAV_MISSION_ACCEPTED",
    "MAV_MISSION_DENIED",
    "MAV_MISSION_ERROR",
    "MAV_MISSION_INVALID_SEQUENCE",
    "MissionClear",
    "MissionDownload",
    "MissionSetCurrent",
    "MissionUpload",
]

MAV_MISSION_ACCEPTED = 0
MAV_MISSION_ERROR = 1
MAV_MISSION_INVALID_SEQUENCE = 13
MAV_MISSION_DENIED = 14


def _strip(item: MissionItemInt) -> MissionItemInt:
    """The item as a record: no addressing, no source."""
    return replace(item, target_system=0, target_component=0, src_system=0, src_component=0)


R = TypeVar("R")


class _MissionMachine(Machine[R]):
    WHAT: ClassVar[str]
    """The transaction's name in errors and `LinkError.step` (e.g. "mission upload")."""

    def __init__(
        self,
        *,
        target: Target,
        mission_type: int = 0,
        gcs: Target = GCS,
        timeouts: Timeouts | None = None,
    ) -> None:
        super().__init__(target=target, gcs=gcs, timeouts=timeouts, what=self.WHAT)
        self.mission_type = mission_type

    def relevant(self, msg: Message) -> bool:
        same_type = getattr(msg, "mission_type", self.mission_type) == self.mission_type
        return same_type and super().relevant(msg)

    def _ack(self, result: int = MAV_MISSION_ACCEPTED) -> MissionAck:
        return MissionAck(
            target_system=self.target.system,
            target_component=self.target.component,
            type=result,
            mission_type=self.mission_type,
        )


class MissionUpload(_MissionMachine[int]):
    """MISSION_COUNT -> (MISSION_REQUEST_INT -> MISSION_ITEM_INT)* -> MISSION_ACK.

    ``result`` is the number of items the vehicle accepted. ``items`` must have seq 0..n-1 in
    order; an empty list is a clear (count 0, spec). ``confirmed`` is False when the upload
    ended on an ERROR answering the last item re-sent after a timeout: the vehicle's ACK of
    the first one may have been lost (ArduPlane 4.6 answers an item outside an upload with
    MISSION_ERROR, GCS_Common.cpp ``handle_mission_item``), so only a read-back can tell.
    """

    # A tuple, not a set literal: mypy joins the two same-shaped request classes of a set into a
    # callable type that is no longer a type[Message].
    accepts = frozenset[type[Message]]((MissionRequestInt, MissionRequest, MissionAck))
    WHAT = "mission upload"

    def __init__(
        self,
        items: Sequence[MissionItemInt],
        *,
        target: Target,
        mission_type: int = 0,
        gcs: Target = GCS,
        timeouts: Timeouts | None = None,
    ) -> None:
        super().__init__(target=target, mission_type=mission_type, gcs=gcs, timeouts=timeouts)
        bad = [i for i, it in enumerate(items) if it.seq != i]
        if bad:
            raise ValueError(
                f"mission items must have seq 0..n-1 in order; item {bad[0]} has "
                f"seq {items[bad[0]].seq}"
            )
        self.items = tuple(
            replace(
                it,
                target_system=target.system,
                target_component=target.component,
                mission_type=mission_type,
            )
            for it in items
        )
        self._highest_requested = -1
        self._last_sent: int | None = None
        self._last_item_resent = False
        self.confirmed = True

    def start(self) -> list[Message]:
        """Send MISSION_COUNT."""
        count = MissionCount(
            target_system=self.target.system,
            target_component=self.target.component,
            count=len(self.items),
            mission_type=self.mission_type,
        )
        return self._send([count], wait_s=self.timeouts.ack_s)

    def on_message(self, msg: Message) -> list[Message]:
        """Answer a request with its item; finish on ACCEPTED; raise on an error ACK."""
        if self.done or not self.relevant(msg):
            return []
        if isinstance(msg, MissionRequestInt | MissionRequest):
            return self._on_request(msg.seq)
        if isinstance(msg, MissionAck):
            return self._on_ack(msg.type)
        return []

    def _on_request(self, seq: int) -> list[Message]:
        if not 0 <= seq < len(self.items):
            raise ProtocolViolation(
                f"mission upload: vehicle requested seq {seq} of a {len(self.items)}-item mission"
            )
        self._highest_requested = max(self._highest_requested, seq)
        self._last_sent = seq
        self._last_item_resent = False  # the vehicle is receiving: what it answers now is real
        return self._send([self.items[seq]], wait_s=self.timeouts.ack_s)

    def on_timeout(self) -> list[Message]:
        """Re-send what waits for an answer; note when that is the last item (its ACK lost?)."""
        out = super().on_timeout()
        if out and self.items and self._last_sent == len(self.items) - 1:
            self._last_item_resent = True
        return out

    def _on_ack(self, result: int) -> list[Message]:
        if result == MAV_MISSION_ERROR and self._last_sent is None:
            # No item of ours is out yet: a stale answer to the previous upload's duplicate item
            # (see MissionDownload). A real refusal of the COUNT repeats until the retries end.
            return []
        if result == MAV_MISSION_ERROR and self._last_item_resent:
            # The re-sent last item met a vehicle no longer receiving: it either took the
            # mission (and its ACK was lost) or dropped the upload. Unknown until read back.
            self.confirmed = False
            return self._finish(len(self.items))
        if result == MAV_MISSION_ACCEPTED:
            if self._highest_requested < len(self.items) - 1:
                raise ProtocolViolation(
                    f"mission upload: ACCEPTED after only {self._highest_requested + 1} of "
                    f"{len(self.items)} items were requested"
                )
            return self._finish(len(self.items))
        if result == MAV_MISSION_INVALID_SEQUENCE:
            # Not final: ArduPilot NACKs a stray item (our re-send of one it took, its request
            # for the next lost) and re-requests on its own timer, 1 s on ArduPlane 4.6. The
            # NACK shows it alive and receiving: the wait is re-armed and the retries start
            # again, or a GCS waiting less than that timer (5 x ack_s) gives up on a vehicle
            # that is about to ask.
            self._advance()
            return []
        stage = (
            "mission upload: count"
            if self._last_sent is None
            else (f"mission upload: item {self._last_sent}")
        )
        raise MissionRejected(result, stage)


class MissionDownload(_MissionMachine[tuple[MissionItemInt, ...]]):
    """MISSION_REQUEST_LIST -> MISSION_COUNT -> (MISSION_REQUEST_INT -> ITEM)* -> MISSION_ACK.

    ``result`` is the tuple of items in seq order, without addressing. The GCS drives: it always
    requests the lowest seq it lacks, so lost, duplicate and out-of-order items are harmless.
    """

    accepts = frozenset({MissionCount, MissionItemInt, MissionAck})
    WHAT = "mission download"

    def __init__(
        self,
        *,
        target: Target,
        mission_type: int = 0,
        gcs: Target = GCS,
        timeouts: Timeouts | None = None,
    ) -> None:
        super().__init__(target=target, mission_type=mission_type, gcs=gcs, timeouts=timeouts)
        self._count: int | None = None
        self._items: dict[int, MissionItemInt] = {}

    def start(self) -> list[Message]:
        """Send MISSION_REQUEST_LIST."""
        ask = MissionRequestList(
            target_system=self.target.system,
            target_component=self.target.component,
            mission_type=self.mission_type,
        )
        return self._send([ask], wait_s=self.timeouts.ack_s)

    def on_message(self, msg: Message) -> list[Message]:
        """Collect the count and the items; ACK when complete; raise on an error ACK."""
        if self.done or not self.relevant(msg):
            return []
        if isinstance(msg, MissionCount):
            if self._count is not None:
                return []  # a second answer to a re-sent REQUEST_LIST
            self._count = msg.count
            return self._request_next()
        if isinstance(msg, MissionItemInt):
            return self._on_item(msg)
        if isinstance(msg, MissionAck) and msg.type == MAV_MISSION_ERROR:
            # Most likely stale: ArduPlane answers an upload's duplicate item (the reply to a
            # re-request that crossed the item in flight) MISSION_ERROR after its ACK, so it
            # arrives during the read-back. A real read failure repeats: the re-requests run
            # out into a LinkTimeout.
            return []
        if isinstance(msg, MissionAck) and msg.type != MAV_MISSION_ACCEPTED:
            raise MissionRejected(msg.type, "mission download")
        return []

    def _on_item(self, item: MissionItemInt) -> list[Message]:
        if self._count is None or item.seq in self._items:
            return []
        if not 0 <= item.seq < self._count:
            raise ProtocolViolation(
                f"mission download: item seq {item.seq} outside the {self._count}-item mission"
            )
        self._items[item.seq] = _strip(item)
        return self._request_next()

    def _request_next(self) -> list[Message]:
        assert self._count is not None
        missing = next((s for s in range(self._count) if s not in self._items), None)
        if missing is None:
            items = tuple(self._items[s] for s in range(self._count))
            return self._finish(items, [self._ack()])
        ask = MissionRequestInt(
            target_system=self.target.system,
            target_component=self.target.component,
            seq=missing,
            mission_type=self.mission_type,
        )
        return self._send([ask], wait_s=self.timeouts.item_s)


class MissionClear(_MissionMachine[None]):
    """MISSION_CLEAR_ALL -> MISSION_ACK; ``result`` is None."""

    accepts = frozenset({MissionAck})
    WHAT = "mission clear"

    def start(self) -> list[Message]:
        """Send MISSION_CLEAR_ALL."""
        clear = MissionClearAll(
            target_system=self.target.system,
            target_component=self.target.component,
            mission_type=self.mission_type,
        )
        return self._send([clear], wait_s=self.timeouts.ack_s)

    def on_message(self, msg: Message) -> list[Message]:
        """Finish on ACCEPTED, raise ``MissionRejected`` on any other result."""
        if self.done or not isinstance(msg, MissionAck) or not self.relevant(msg):
            return []
        if msg.type != MAV_MISSION_ACCEPTED:
            raise MissionRejected(msg.type, "mission clear")
        return self._finish(None)


class MissionSetCurrent(CommandTransaction):
    """MAV_CMD_DO_SET_MISSION_CURRENT (224) param1 = seq.

    Done on its COMMAND_ACK ACCEPTED, or on a MISSION_CURRENT showing ``seq`` (the spec's success
    signal, for vehicles that only broadcast). ``result`` is the MAV_RESULT or -1 for the latter.
    """

    accepts = frozenset({CommandAck, MissionCurrent})

    def __init__(
        self, seq: int, *, target: Target, gcs: Target = GCS, timeouts: Timeouts | None = None
    ) -> None:
        if seq < 0:
            raise ValueError(f"mission seq must be >= 0, got {seq}")
        super().__init__(
            MAV_CMD_DO_SET_MISSION_CURRENT,
            (float(seq), 0.0),
            target=target,
            gcs=gcs,
            timeouts=timeouts,
            what=f"set mission current {seq}",
        )
        self.seq = seq

    def on_message(self, msg: Message) -> list[Message]:
        """COMMAND_ACK as for any command; a MISSION_CURRENT at ``seq`` also confirms."""
        if isinstance(msg, MissionCurrent):
            if not self.done and self.relevant(msg) and msg.seq == self.seq:
                return self._finish(-1)
            return []
        return super().on_message(msg)
