"""Scripted vehicles for the sans-I/O machines: no sockets, no clock, lossy on request.

``MissionVehicle`` follows the mission protocol's recommendation for a vehicle (PX4's behaviour):
drop a stray item and re-request the expected seq, re-ACK a duplicate last item (or, with
``reack_last_item=False``, answer it MISSION_ERROR as ArduPlane 4.6 answers every item outside an
upload), answer download requests statelessly. ``pump`` plays machine and vehicle against each
other; when nothing is in flight the vehicle's own (shorter) timer fires first, then the GCS's.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field, fields, replace

from ferry_gcs.mavlink.messages import (
    Message,
    MissionAck,
    MissionClearAll,
    MissionCount,
    MissionItemInt,
    MissionRequestInt,
    MissionRequestList,
)

VEHICLE = (1, 1)
GCS = (255, 190)
PREARM_CHECK = 0x10000000
READY = {
    "onboard_control_sensors_present": PREARM_CHECK,
    "onboard_control_sensors_enabled": PREARM_CHECK,
    "onboard_control_sensors_health": PREARM_CHECK,
}
"""SYS_STATUS fields of an ArduPilot whose pre-arm checks pass."""


def vmsg(
    cls: type[Message], *, src: tuple[int, int] = VEHICLE, to: tuple[int, int] = GCS, **kw: object
) -> Message:
    """A message as the vehicle ``src`` sends it to the GCS ``to``."""
    names = {f.name for f in fields(cls)}
    if "target_system" in names:
        kw.setdefault("target_system", to[0])
        kw.setdefault("target_component", to[1])
    return cls(src_system=src[0], src_component=src[1], **kw)  # type: ignore[arg-type]


def record(item: MissionItemInt) -> MissionItemInt:
    """The item without addressing (what the codec and the download result hold)."""
    return replace(item, target_system=0, target_component=0, src_system=0, src_component=0)


@dataclass
class MissionVehicle:
    """A mission server; ``stored`` changes only on a complete, accepted upload."""

    stored: list[MissionItemInt] = field(default_factory=list)
    incoming: list[MissionItemInt] | None = None
    received: list[Message] = field(default_factory=list)
    reack_last_item: bool = True

    def handle(self, msg: Message) -> list[Message]:
        self.received.append(msg)
        if isinstance(msg, MissionCount):
            self.incoming = []
            return self._next_or_ack()
        if isinstance(msg, MissionItemInt):
            if self.incoming is None:
                # A duplicate last item: the ACK was lost. ArduPlane: ERROR (not receiving).
                return [vmsg(MissionAck, type=0 if self.reack_last_item else 1)]
            if msg.seq != len(self.incoming):
                return [self._request()]
            self.incoming.append(record(msg))
            return self._next_or_ack()
        if isinstance(msg, MissionRequestList):
            return [vmsg(MissionCount, count=len(self.stored))]
        if isinstance(msg, MissionRequestInt):
            return [
                replace(
                    self.stored[msg.seq],
                    src_system=1,
                    src_component=1,
                    target_system=255,
                    target_component=190,
                )
            ]
        if isinstance(msg, MissionClearAll):
            self.stored = []
            return [vmsg(MissionAck, type=0)]
        return []

    def _request(self) -> Message:
        assert self.incoming is not None
        return vmsg(MissionRequestInt, seq=len(self.incoming))

    def _next_or_ack(self) -> list[Message]:
        assert self.incoming is not None
        count = next(m.count for m in reversed(self.received) if isinstance(m, MissionCount))
        if len(self.incoming) < count:
            return [self._request()]
        self.stored, self.incoming = self.incoming, None
        return [vmsg(MissionAck, type=0)]

    def on_timeout(self) -> list[Message]:
        return [self._request()] if self.incoming is not None else []


Drop = Callable[[str, Message], bool]


def drop_first(pred: Callable[[str, Message], bool], n: int = 1) -> tuple[Drop, list[Message]]:
    """A drop rule losing the first ``n`` messages matching ``pred(direction, msg)``."""
    dropped: list[Message] = []

    def drop(direction: str, msg: Message) -> bool:
        if len(dropped) < n and pred(direction, msg):
            dropped.append(msg)
            return True
        return False

    return drop, dropped


@dataclass
class Trace:
    up: list[Message] = field(default_factory=list)
    """Everything the machine sent (before loss)."""
    gcs_timeouts: int = 0
    vehicle_timeouts: int = 0


def pump(
    machine,
    vehicle: MissionVehicle,
    *,
    drop: Drop = lambda d, m: False,
    max_steps: int = 2000,
    vehicle_timer: bool = True,
) -> Trace:
    """Run machine and vehicle until the machine is done (bounded by ``max_steps``)."""
    trace = Trace()
    to_vehicle = list(machine.start())
    trace.up += to_vehicle
    to_gcs: list[Message] = []
    for _ in range(max_steps):
        if machine.done:
            return trace
        if to_vehicle:
            m = to_vehicle.pop(0)
            if not drop("up", m):
                to_gcs += vehicle.handle(m)
            continue
        if to_gcs:
            m = to_gcs.pop(0)
            out = [] if drop("down", m) else machine.on_message(m)
            trace.up += out
            to_vehicle += out
            continue
        out = vehicle.on_timeout() if vehicle_timer else []
        if out:
            trace.vehicle_timeouts += 1
            to_gcs += out
            continue
        trace.gcs_timeouts += 1
        out = machine.on_timeout()
        trace.up += out
        to_vehicle += out
    raise AssertionError(f"{machine.what} did not finish in {max_steps} steps")
