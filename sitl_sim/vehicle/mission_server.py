"""Vehicle side of the MAVLink mission protocol, sans-I/O, with an injected clock.

Upload: MISSION_COUNT -> (MISSION_REQUEST_INT -> MISSION_ITEM_INT)* -> MISSION_ACK (as ArduPlane:
the legacy MISSION_REQUEST, answered with MISSION_ITEM_INT or MISSION_ITEM alike). The vehicle
drives it and owns the timeouts: the pending request is re-sent every ``retry_s`` and the upload
is abandoned (OPERATION_CANCELLED) ``abandon_s`` after its last received item (or its COUNT).
ArduPlane 4.6.2 (libraries/GCS_MAVLink/MissionItemProtocol.cpp ``update()``): 1 s and 8 s
(``upload_timeout_ms``); PX4: 0.25 s and 5 s; the personality sets them.

While an upload is open, as ArduPlane: a download (MISSION_REQUEST_LIST, MISSION_REQUEST_INT,
MISSION_REQUEST) is DENIED whoever asks, the uploader included; a COUNT, an item or a CLEAR_ALL
from another (system, component) is DENIED; a COUNT from the uploader itself drops its upload
and starts the new one; a CLEAR_ALL from it drops the upload and clears. So an upload left half
open (a GCS restarted mid-upload, an intact COUNT in line noise) refuses every download, and
another peer's upload, until ``abandon_s`` after its last item; the ground station retries a
DENIED transfer for 10 s (``VehicleClient._while_busy``), longer than ArduPlane's 8 s. ArduPlane
keeps that state per mission type; here only the mission (type 0) can be uploaded, so fence and
rally list requests are answered (count 0) during a mission upload, as there.

With ``arduplane_protocol`` (the ArduPlane personality) the rest of MissionItemProtocol 4.6.2 as
well, read from its source: an out-of-sequence or duplicate item is answered MISSION_ACK
INVALID_SEQUENCE, whoever sends it, and the request timer re-asks (PX4's choice, without the
flag: drop it and re-request at once); the stored mission is edited in place, so an upload that
ends unfinished (cancelled, a bad item, restarted, or a count refused) leaves the first items it
got over the old mission truncated to the new count (``_in_place``), where PX4 keeps the old
mission until a complete, accepted upload; a legacy MISSION_REQUEST is answered during an upload
(only MISSION_REQUEST_INT and the list are DENIED); a download request past the mission's end is
answered MISSION_COUNT and MISSION_ERROR; mission types other than 0, 1, 2 (255 "all" among
them) are UNSUPPORTED, their item requests unanswered. The SITL's autopilot takes an in-place
change when the upload ends, where ArduPlane would fly each item as it lands: the same between
tours, which is when a ground station uploads. A duplicate last item after the ACK is re-ACKed
(``reack_last_item``, PX4) or, as ArduPlane, no longer receiving, answered ERROR like any item
outside an upload.
Download is answered statelessly. Item 0 is home (ArduPilot): whatever is uploaded there is
replaced by the current home on read-back. With ``home_item=False`` (PX4) the wire mission has
no home: wire seq k is stored at index k + 1 behind the home, and read back as seq k.
Fence and rally are not supported.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace

from sitl_sim.vehicle.mission_items import (
    MissionItem,
    Result,
    check_item,
    item_from_legacy,
    readback_frame,
    stored_as_arduplane,
)
from sitl_sim.vehicle.outgoing import Outgoing, Source

__all__ = ["MAX_ITEMS", "MissionServer"]

_ARDUPILOT_TYPES = (0, 1, 2)
"""Mission types ArduPilot has a MissionItemProtocol for: mission, fence, rally."""
_ITEM_REQUESTS = ("MISSION_REQUEST_INT", "MISSION_REQUEST")
"""Of an unknown type ArduPilot leaves these unanswered (GCS_Common.cpp returns at once)."""
MAX_ITEMS = 700
"""Storage limit (ArduPilot boards keep a few hundred items): more is NO_SPACE."""
_MISSION = 0


@dataclass(slots=True)
class _Upload:
    peer: Source
    count: int
    items: list[MissionItem]
    last_tx_s: float
    last_progress_s: float


class MissionServer:
    """The autopilot's mission store and transfer protocol.

    Parameters
    ----------
    home : callable () -> MissionItem
        Current home as item 0 (read-back and the stored mission's first item).
    clock : callable () -> float
        Monotonic time [s]; the protocol's timeouts are wall-clock, not simulated time.
    retry_s : float
        Resend the pending MISSION_REQUEST_INT after this much silence [s].
    abandon_s : float
        Cancel an upload (OPERATION_CANCELLED) this long after its last received item, or its
        COUNT [s]; until then every download and another peer's upload is DENIED.
    home_item : bool
        Wire seq 0 is home (ArduPilot); False: the wire mission starts at the first item (PX4).
    legacy_request : bool
        Ask for upload items with MISSION_REQUEST (ArduPilot) instead of MISSION_REQUEST_INT.
    arduplane_storage : bool
        Keep items as ArduPlane does (whole-metre radii, ``stored_as_arduplane``) and answer a
        MISSION_REQUEST_INT with the non-INT frame number (``readback_frame``).
    reack_last_item : bool
        ACK again a repeat of the last upload's last item from its uploader (the GCS missed the
        ACK; PX4); False: ERROR, as ArduPlane answers every item outside an upload.
    busy_until_s : float
        Until this clock time a MISSION_COUNT is refused with NO_SPACE (ArduPlane for ≈ 1 s
        after boot, docs/SITL.md).
    arduplane_protocol : bool
        The rest of ArduPlane's MissionItemProtocol (module docstring): stray items NACKed
        INVALID_SEQUENCE, the mission edited in place, legacy requests answered during an
        upload, COUNT + ERROR past the end, unknown mission types UNSUPPORTED.
    """

    def __init__(
        self,
        *,
        home: Callable[[], MissionItem],
        clock: Callable[[], float],
        retry_s: float = 0.25,
        abandon_s: float = 5.0,
        component: int = 1,
        home_item: bool = True,
        legacy_request: bool = False,
        arduplane_storage: bool = False,
        reack_last_item: bool = True,
        busy_until_s: float = -math.inf,
        arduplane_protocol: bool = False,
    ) -> None:
        self._home = home
        self._offset = 0 if home_item else 1
        """Internal index − wire seq."""
        self._clock = clock
        self._retry_s = retry_s
        self._abandon_s = abandon_s
        self._comp = component
        self._legacy_request = legacy_request
        self._arduplane = arduplane_storage
        self._reack_last_item = reack_last_item
        self.busy_until_s = busy_until_s
        self._ardu_protocol = arduplane_protocol
        self._items: tuple[MissionItem, ...] = ()
        self._upload: _Upload | None = None
        self._last_accepted: tuple[Source, int] | None = None
        self.version = 0
        """Bumped on every accepted change of the mission (the autopilot watches it)."""

    @property
    def items(self) -> tuple[MissionItem, ...]:
        """The stored mission, item 0 = current home."""
        return (self._home(), *self._items[1:]) if self._items else (self._home(),)

    @property
    def busy(self) -> bool:
        """An upload is in progress."""
        return self._upload is not None

    def clear(self) -> None:
        """Drop the mission (home stays)."""
        self._items = ()
        self.version += 1

    # ---------------------------------------------------------------- dispatch
    def on_message(self, msg: object, src: Source) -> list[Outgoing]:
        """Handle one mission-protocol message from ``src``; return what to send."""
        kind = msg.get_type()  # type: ignore[attr-defined]
        handler = _HANDLERS.get(kind)
        if handler is None:
            return []
        mtype = getattr(msg, "mission_type", _MISSION)
        if self._ardu_protocol and mtype not in _ARDUPILOT_TYPES:
            # GCS_Common.cpp: no MissionItemProtocol for the type (255 "all" too).
            if kind in _ITEM_REQUESTS:
                return []
            return [self._ack(src, Result.UNSUPPORTED, mission_type=mtype)]
        if mtype not in (_MISSION, 255):
            return self._other_type(kind, msg, src)
        return handler(self, msg, src)

    def poll(self) -> list[Outgoing]:
        """Timeouts: re-request the pending item or abandon the upload."""
        up = self._upload
        if up is None:
            return []
        now_s = self._clock()
        if now_s - up.last_progress_s > self._abandon_s:
            self._end_unfinished()
            return [self._ack(up.peer, Result.OPERATION_CANCELLED)]
        if now_s - up.last_tx_s >= self._retry_s:
            return [self._request(up)]
        return []

    # ---------------------------------------------------------------- upload
    def _on_count(self, msg: object, src: Source) -> list[Outgoing]:
        if self._upload is not None and self._upload.peer != src:
            return [self._ack(src, Result.DENIED)]
        # The uploader's own COUNT: its open upload (if any) ends here, whatever the answer.
        self._end_unfinished()
        count = int(msg.count)  # type: ignore[attr-defined]
        if self._clock() < self.busy_until_s:
            return [self._ack(src, Result.NO_SPACE)]
        if count == 0:
            self.clear()
            return [self._ack(src, Result.ACCEPTED)]
        if count > MAX_ITEMS:
            return [self._ack(src, Result.NO_SPACE)]
        now_s = self._clock()
        self._upload = _Upload(
            peer=src, count=count, items=[], last_tx_s=now_s, last_progress_s=now_s
        )
        return [self._request(self._upload)]

    def _on_item(self, msg: object, src: Source, *, legacy: bool = False) -> list[Outgoing]:
        item = item_from_legacy(msg) if legacy else MissionItem.from_msg(msg)
        up = self._upload
        if up is None:
            if self._reack_last_item and self._last_accepted == (src, item.seq):
                return [self._ack(src, Result.ACCEPTED)]
            return [self._ack(src, Result.ERROR)]
        if self._ardu_protocol and item.seq != len(up.items):
            # MissionItemProtocol::handle_mission_item checks the seq first, whoever sent it;
            # the 1 s request timer asks again.
            return [self._ack(src, Result.INVALID_SEQUENCE)]
        if up.peer != src:
            return [self._ack(src, Result.DENIED)]
        if item.seq != len(up.items):
            # Duplicate or out of order: drop it and ask again for the one we need.
            return [self._request(up)]
        item = replace(item, seq=item.seq + self._offset, current=0)
        result = check_item(item)
        if result != Result.ACCEPTED:
            self._end_unfinished()
            return [self._ack(src, result)]
        up.items.append(stored_as_arduplane(item) if self._arduplane else item)
        up.last_progress_s = self._clock()
        if len(up.items) < up.count:
            return [self._request(up)]
        return self._commit(up)

    def _in_place(self, up: _Upload) -> tuple[MissionItem, ...]:
        """ArduPlane's store during ``up``: the old mission truncated to the new count at the
        COUNT (``MissionItemProtocol_Waypoints::truncate``), each item received written over
        its index (``replace_item``/``append_item``)."""
        old = self._items[: up.count]
        return tuple(up.items) + old[len(up.items) :]

    def _end_unfinished(self) -> None:
        """The open upload (if any) ends without its ACK; ArduPlane keeps what it wrote."""
        up, self._upload = self._upload, None
        if up is None or not self._ardu_protocol:
            return
        stored = self._in_place(up)
        if stored != self._items:
            self._items = stored
            self.version += 1

    def _commit(self, up: _Upload) -> list[Outgoing]:
        self._upload = None
        # Without a home item on the wire the first stored index is home's (``items`` fills it).
        self._items = (self._home(),) * self._offset + tuple(up.items)
        self._last_accepted = (up.peer, up.count - 1)
        self.version += 1
        return [self._ack(up.peer, Result.ACCEPTED)]

    # ---------------------------------------------------------------- download, clear
    def _on_request_list(self, msg: object, src: Source) -> list[Outgoing]:
        if self._upload is not None:
            # ArduPlane: "someone is uploading a mission; reject fetching of points until done
            # or timeout", the uploader itself too.
            return [self._ack(src, Result.DENIED)]
        return [self._count(src, len(self.items) - self._offset)]

    def _on_request(self, msg: object, src: Source, *, legacy: bool = False) -> list[Outgoing]:
        # ArduPlane DENIES only MISSION_REQUEST_INT during an upload (its legacy handler lacks
        # the check) and answers the legacy one from the store as edited so far.
        live = self._upload is not None and self._ardu_protocol and legacy
        if self._upload is not None and not live:
            return [self._ack(src, Result.DENIED)]
        seq = int(msg.seq)  # type: ignore[attr-defined]
        items = self.items[self._offset :]
        if live:
            assert self._upload is not None
            items = (self._home(), *self._in_place(self._upload)[1:])
        if self._ardu_protocol and seq != 0 and not 0 <= seq < len(items):
            # get_item: "educate the GCS on the actual size of the mission", then ERROR.
            return [self._count(src, len(items)), self._ack(src, Result.ERROR)]
        if not 0 <= seq < len(items):
            return [self._ack(src, Result.INVALID_SEQUENCE)]
        item = replace(items[seq], seq=seq)
        if legacy:
            return [
                Outgoing(name="mission_item", component=self._comp, fields=item.legacy_fields(src))
            ]
        if self._arduplane:
            item = replace(item, frame=readback_frame(item.frame))
        return [Outgoing(name="mission_item_int", component=self._comp, fields=item.fields(src))]

    def _on_clear(self, msg: object, src: Source) -> list[Outgoing]:
        if self._upload is not None and self._upload.peer != src:
            return [self._ack(src, Result.DENIED)]
        self._end_unfinished()
        self.clear()
        return [self._ack(src, Result.ACCEPTED)]

    def _other_type(self, kind: str, msg: object, src: Source) -> list[Outgoing]:
        # Fence/rally: downloads see an empty list (GCSs ask on connect), the rest is refused.
        mtype = int(msg.mission_type)  # type: ignore[attr-defined]
        if kind == "MISSION_REQUEST_LIST":
            return [self._count(src, 0, mission_type=mtype)]
        if kind in (
            "MISSION_COUNT",
            "MISSION_ITEM_INT",
            "MISSION_CLEAR_ALL",
            "MISSION_REQUEST_INT",
        ):
            return [self._ack(src, Result.UNSUPPORTED, mission_type=mtype)]
        return []

    # ---------------------------------------------------------------- helpers
    def _request(self, up: _Upload) -> Outgoing:
        up.last_tx_s = self._clock()
        name = "mission_request" if self._legacy_request else "mission_request_int"
        return self._to(up.peer, name, seq=len(up.items), mission_type=_MISSION)

    def _count(self, dst: Source, count: int, *, mission_type: int = _MISSION) -> Outgoing:
        return self._to(dst, "mission_count", count=count, mission_type=mission_type)

    def _ack(self, dst: Source, result: int, *, mission_type: int = _MISSION) -> Outgoing:
        return self._to(dst, "mission_ack", type=result, mission_type=mission_type)

    def _to(self, dst: Source, name: str, **fields: int) -> Outgoing:
        """Message ``name`` from the autopilot, addressed to ``dst``."""
        return Outgoing(
            name=name,
            component=self._comp,
            fields={"target_system": dst[0], "target_component": dst[1], **fields},
        )


_HANDLERS: dict[str, Callable[..., list[Outgoing]]] = {
    "MISSION_COUNT": MissionServer._on_count,
    "MISSION_ITEM_INT": MissionServer._on_item,
    "MISSION_ITEM": lambda self, m, s: MissionServer._on_item(self, m, s, legacy=True),
    "MISSION_REQUEST_LIST": MissionServer._on_request_list,
    "MISSION_REQUEST_INT": MissionServer._on_request,
    "MISSION_REQUEST": lambda self, m, s: MissionServer._on_request(self, m, s, legacy=True),
    "MISSION_CLEAR_ALL": MissionServer._on_clear,
}
"""MISSION_ACK from the GCS ends a download; nothing to do (downloads are stateless)."""
