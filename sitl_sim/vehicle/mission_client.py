"""Ground-station side of a mission download, sans-I/O, for the field companion
(docs/PROTOCOL.md §4).

MISSION_REQUEST_LIST -> MISSION_COUNT -> (MISSION_REQUEST_INT -> MISSION_ITEM_INT)* ->
MISSION_ACK. The client drives it: the pending request is re-sent every ``retry_s`` and the
download given up after ``give_up_s`` without progress (a DENIED autopilot, busy with a GCS's
upload, is simply asked again). Only replies addressed to our (system, component) count, so a
GCS reading the same mission back on the same link cannot confuse us.
"""

from __future__ import annotations

from collections.abc import Callable

from sitl_sim.vehicle.mission_items import MissionItem
from sitl_sim.vehicle.outgoing import Outgoing, Source

__all__ = ["MissionDownload"]

_MISSION = 0


class MissionDownload:
    """Downloads the autopilot's mission on demand; ``items`` holds the last complete one.

    Parameters
    ----------
    us : (int, int)
        Our (system, component): replies must be addressed to it.
    autopilot : (int, int)
        The autopilot's (system, component).
    clock : callable () -> float
        Monotonic wall time [s].
    """

    def __init__(
        self,
        *,
        us: Source,
        autopilot: Source,
        clock: Callable[[], float],
        retry_s: float = 0.25,
        give_up_s: float = 5.0,
    ) -> None:
        self._us = us
        self._ap = autopilot
        self._clock = clock
        self._retry_s = retry_s
        self._give_up_s = give_up_s
        self.items: tuple[MissionItem, ...] | None = None
        """The last complete download (item 0 = home), None before the first."""
        self.version = 0
        """Bumped on every completed download."""
        self.failed = 0
        """Downloads given up so far."""
        self._count: int | None = None
        self._got: list[MissionItem] = []
        self._active = False
        self._last_tx_s = 0.0
        self._progress_s = 0.0

    @property
    def busy(self) -> bool:
        """A download is in progress."""
        return self._active

    def start(self) -> list[Outgoing]:
        """Begin a (fresh) download; a running one restarts."""
        self._active, self._count, self._got = True, None, []
        self._progress_s = self._clock()
        return [self._ask()]

    def poll(self) -> list[Outgoing]:
        """Re-send the pending request, or give up after ``give_up_s`` without progress."""
        if not self._active:
            return []
        now_s = self._clock()
        if now_s - self._progress_s > self._give_up_s:
            self._active = False
            self.failed += 1
            return []
        return [self._ask()] if now_s - self._last_tx_s >= self._retry_s else []

    def on_message(self, msg: object) -> list[Outgoing]:
        """MISSION_COUNT / MISSION_ITEM_INT addressed to us."""
        if not self._active or not self._for_us(msg):
            return []
        kind = msg.get_type()  # type: ignore[attr-defined]
        if kind == "MISSION_COUNT" and self._count is None:
            self._count = int(msg.count)  # type: ignore[attr-defined]
        elif kind == "MISSION_ITEM_INT" and self._count is not None:
            if int(msg.seq) != len(self._got):  # type: ignore[attr-defined]
                return []  # a late duplicate: the pending request stands
            self._got.append(MissionItem.from_msg(msg))
        else:
            return []
        self._progress_s = self._clock()
        if len(self._got) < self._count:
            return [self._ask()]
        self.items, self._active = tuple(self._got), False
        self.version += 1
        return [
            Outgoing(
                name="mission_ack",
                component=self._us[1],
                fields={
                    "target_system": self._ap[0],
                    "target_component": self._ap[1],
                    "type": 0,
                    "mission_type": _MISSION,
                },
            )
        ]

    def _for_us(self, msg: object) -> bool:
        src = (msg.get_srcSystem(), msg.get_srcComponent())  # type: ignore[attr-defined]
        dst = (getattr(msg, "target_system", -1), getattr(msg, "target_component", -1))
        return src == self._ap and dst == self._us and getattr(msg, "mission_type", 0) == 0

    def _ask(self) -> Outgoing:
        self._last_tx_s = self._clock()
        target = {
            "target_system": self._ap[0],
            "target_component": self._ap[1],
            "mission_type": _MISSION,
        }
        if self._count is None:
            return Outgoing(name="mission_request_list", component=self._us[1], fields=target)
        return Outgoing(
            name="mission_request_int",
            component=self._us[1],
            fields={**target, "seq": len(self._got)},
        )
