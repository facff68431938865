"""Sans-I/O parameter protocol: set with echo confirmation, fetch-all, read by name
(docs/PROTOCOL.md §2).

A component answers PARAM_SET by broadcasting PARAM_VALUE with the value it now holds, also
when it refused the set (then the old value). So a set is confirmed when the echo equals the
wanted value in REAL32, and refused when the echo differs: ``ParamRefused`` names the param. An
echo whose ``param_type`` is not REAL32 is a ``ProtocolViolation``.
``ParamSetBatch`` sends every set at once and collects the echoes in any order, re-sending only
the unconfirmed ones on a timeout (one round trip instead of one per param). Nothing counts as
set until echoed; a param that must come last (the ferry radio's TOUR_ID) goes in a batch of its
own afterwards.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Mapping

from ferry_gcs.errors import LinkError, ProtocolViolation
from ferry_gcs.mavlink.machine import GCS, Machine, Timeouts
from ferry_gcs.mavlink.messages import (
    MAV_PARAM_TYPE_REAL32,
    Message,
    ParamRequestList,
    ParamRequestRead,
    ParamSet,
    ParamValue,
    Target,
)

__all__ = ["ParamFetchAll", "ParamRead", "ParamRefused", "ParamSetBatch", "as_real32"]

_MAX_ID_CHARS = 16
_READS_PER_RETRY = 8
"""Missing indices re-read by one fetch-all timeout (a burst the component can pace)."""


class ParamRefused(LinkError):
    """A component echoed a value other than the one set: it refused the set."""

    def __init__(self, name: str, component: int, wanted: float, echoed: float) -> None:
        super().__init__(
            f"param {name} on component {component}: set {wanted:g}, "
            f"component kept {echoed:g} (refused or out of range)"
        )
        self.name = name
        self.component = component
        self.wanted = wanted
        self.echoed = echoed


def as_real32(value: float) -> float:
    """``value`` rounded to MAV_PARAM_TYPE_REAL32, the precision it travels with."""
    return float(struct.unpack("<f", struct.pack("<f", value))[0])


def _check_name(name: str) -> None:
    if not name or len(name) > _MAX_ID_CHARS or not name.isascii():
        raise ValueError(f"param id must be 1..16 ASCII characters, got {name!r}")


class ParamSetBatch(Machine[dict[str, float]]):
    """Every PARAM_SET at once, each confirmed by its echo; ``result`` = confirmed values.

    Echoes may come in any order. A timeout re-sends the sets still unconfirmed (and only
    those); each new echo is progress, so the retry budget counts silences, not params.
    """

    accepts = frozenset({ParamValue})

    def __init__(
        self,
        values: Mapping[str, float],
        *,
        target: Target,
        gcs: Target = GCS,
        timeouts: Timeouts | None = None,
    ) -> None:
        super().__init__(
            target=target,
            gcs=gcs,
            timeouts=timeouts,
            what=f"param set on component {target.component}",
        )
        for name, value in values.items():
            _check_name(name)
            if math.isnan(value):
                raise ValueError(f"param {name}: NaN cannot be set")
        self._wanted = dict(values)
        self._confirmed: dict[str, float] = {}

    def start(self) -> list[Message]:
        """Send every PARAM_SET (done at once when there is nothing to set)."""
        if not self._wanted:
            return self._finish({})
        return self._send(self._sets(), wait_s=self.timeouts.ack_s)

    def on_message(self, msg: Message) -> list[Message]:
        """Check each echo against its set; raise ``ParamRefused`` when one differs."""
        if self.done or not isinstance(msg, ParamValue) or not self.relevant(msg):
            return []
        name = msg.param_id
        if name not in self._wanted or name in self._confirmed:
            return []
        wanted = self._wanted[name]
        if msg.param_type != MAV_PARAM_TYPE_REAL32:
            # Every ferry param is REAL32: an echo of another type is not our set confirmed
            # (an INT32 echo's param_value holds the integer's bytes, not the value).
            raise ProtocolViolation(
                f"param {name} on component {self.target.component}: "
                f"echoed with param_type {msg.param_type}, not REAL32 "
                f"({MAV_PARAM_TYPE_REAL32}): refused"
            )
        if as_real32(msg.param_value) != as_real32(wanted):
            raise ParamRefused(name, self.target.component, wanted, msg.param_value)
        self._confirmed[name] = msg.param_value
        if len(self._confirmed) == len(self._wanted):
            return self._finish({n: self._confirmed[n] for n in self._wanted})
        self._advance(resend=self._sets())
        return []

    def _sets(self) -> list[Message]:
        return [
            ParamSet(
                target_system=self.target.system,
                target_component=self.target.component,
                param_id=name,
                param_value=float(value),
                param_type=MAV_PARAM_TYPE_REAL32,
            )
            for name, value in self._wanted.items()
            if name not in self._confirmed
        ]

    def _waiting_for(self) -> str:
        missing = [n for n in self._wanted if n not in self._confirmed]
        return f"echo of {', '.join(missing)}"


class ParamRead(Machine[float]):
    """PARAM_REQUEST_READ by name -> PARAM_VALUE; ``result`` is the value."""

    accepts = frozenset({ParamValue})

    def __init__(
        self, name: str, *, target: Target, gcs: Target = GCS, timeouts: Timeouts | None = None
    ) -> None:
        _check_name(name)
        super().__init__(
            target=target,
            gcs=gcs,
            timeouts=timeouts,
            what=f"param read {name} on component {target.component}",
        )
        self.name = name

    def start(self) -> list[Message]:
        """Send PARAM_REQUEST_READ (param_index -1: by name)."""
        ask = ParamRequestRead(
            target_system=self.target.system,
            target_component=self.target.component,
            param_id=self.name,
            param_index=-1,
        )
        return self._send([ask], wait_s=self.timeouts.ack_s)

    def on_message(self, msg: Message) -> list[Message]:
        """Finish on the PARAM_VALUE of our name."""
        if self.done or not isinstance(msg, ParamValue) or not self.relevant(msg):
            return []
        return self._finish(msg.param_value) if msg.param_id == self.name else []


class ParamFetchAll(Machine[dict[str, float]]):
    """PARAM_REQUEST_LIST -> every PARAM_VALUE; re-reads missing indices on timeout.

    ``result`` maps name -> value in index order.
    """

    accepts = frozenset({ParamValue})

    def __init__(
        self, *, target: Target, gcs: Target = GCS, timeouts: Timeouts | None = None
    ) -> None:
        super().__init__(
            target=target,
            gcs=gcs,
            timeouts=timeouts,
            what=f"param fetch on component {target.component}",
        )
        self._count: int | None = None
        self._by_index: dict[int, tuple[str, float]] = {}

    def start(self) -> list[Message]:
        """Send PARAM_REQUEST_LIST."""
        ask = ParamRequestList(
            target_system=self.target.system, target_component=self.target.component
        )
        return self._send([ask], wait_s=self.timeouts.ack_s)

    def on_message(self, msg: Message) -> list[Message]:
        """Store each value by index; finish when all ``param_count`` indices are in."""
        if self.done or not isinstance(msg, ParamValue) or not self.relevant(msg):
            return []
        if self._count is None:
            self._count = msg.param_count
        elif msg.param_count != self._count:
            raise self._error(
                ProtocolViolation, f"param_count changed from {self._count} to {msg.param_count}"
            )
        if not 0 <= msg.param_index < self._count or msg.param_index in self._by_index:
            return []
        self._by_index[msg.param_index] = (msg.param_id, msg.param_value)
        self._advance()
        if len(self._by_index) == self._count:
            return self._finish(dict(self._by_index[i] for i in range(self._count)))
        return []

    def on_timeout(self) -> list[Message]:
        """Re-send the list request, or once the count is known re-read the missing indices."""
        if self._count is not None:
            missing = [i for i in range(self._count) if i not in self._by_index]
            self._resend_instead(
                [
                    ParamRequestRead(
                        target_system=self.target.system,
                        target_component=self.target.component,
                        param_id="",
                        param_index=i,
                    )
                    for i in missing[:_READS_PER_RETRY]
                ]
            )
        return super().on_timeout()
