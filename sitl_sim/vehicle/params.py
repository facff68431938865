"""The MAVLink parameter protocol for one component, sans-I/O (docs/PROTOCOL.md §2).

Every value is REAL32 (MAV_PARAM_TYPE 9). PARAM_REQUEST_LIST sends them all; PARAM_REQUEST_READ
answers by name or by index; PARAM_SET validates and broadcasts PARAM_VALUE with the resulting
value: the new one, or the OLD one when the set is refused (out of range, not an integer where one
is needed, read-only). The set of names never changes after start (param_count is constant).
"""

from __future__ import annotations

import math
import struct
from collections.abc import Callable
from dataclasses import dataclass

from sitl_sim.vehicle.outgoing import Outgoing, statustext

__all__ = ["REAL32", "ParamSpec", "ParamTable", "text_field"]

REAL32 = 9


@dataclass(frozen=True, slots=True, kw_only=True)
class ParamSpec:
    """One parameter: name (≤ 16 chars), default and the closed range a set must fall in."""

    name: str
    default: float
    lo: float = -math.inf
    hi: float = math.inf
    integer: bool = False
    read_only: bool = False
    allow_zero: bool = False
    """Accept exactly 0 even when ``lo`` > 0 (e.g. D_MAX_M: 0 = none)."""

    def accepts(self, value: float) -> bool:
        """Whether a PARAM_SET to ``value`` is taken."""
        if self.read_only or not math.isfinite(value):
            return False
        if self.integer and value != math.floor(value):
            return False
        if self.allow_zero and value == 0.0:
            return True
        return self.lo <= value <= self.hi


class ParamTable:
    """Parameters of one component.

    Parameters
    ----------
    specs : sequence of ParamSpec
        In index order.
    component : int
        Our component id (answers requests to it or to 0 = all).
    on_set : callable (name, value) -> None, optional
        Told about every accepted change.
    """

    def __init__(
        self,
        specs: list[ParamSpec],
        *,
        component: int,
        on_set: Callable[[str, float], None] | None = None,
    ) -> None:
        if len({s.name for s in specs}) != len(specs) or any(len(s.name) > 16 for s in specs):
            raise ValueError("parameter names must be unique and at most 16 characters")
        self._specs = list(specs)
        self._index = {s.name: i for i, s in enumerate(specs)}
        self._values = [_f32(s.default) for s in specs]
        self._comp = component
        self._on_set = on_set

    def __getitem__(self, name: str) -> float:
        return self._values[self._index[name]]

    def values(self) -> dict[str, float]:
        """Every name and its current value."""
        return {s.name: v for s, v in zip(self._specs, self._values, strict=True)}

    def on_message(self, msg: object) -> list[Outgoing]:
        """Handle PARAM_REQUEST_LIST / PARAM_REQUEST_READ / PARAM_SET addressed to us."""
        kind = msg.get_type()  # type: ignore[attr-defined]
        if kind == "PARAM_REQUEST_LIST":
            return [self._value(i) for i in range(len(self._specs))]
        if kind == "PARAM_REQUEST_READ":
            return self._read(msg)
        if kind == "PARAM_SET":
            return self._set(text_field(msg.param_id), float(msg.param_value))  # type: ignore[attr-defined]
        return []

    def _read(self, msg: object) -> list[Outgoing]:
        index = int(msg.param_index)  # type: ignore[attr-defined]
        if index < 0:
            index = self._index.get(text_field(msg.param_id), -1)  # type: ignore[attr-defined]
        if not 0 <= index < len(self._specs):
            return []
        return [self._value(index)]

    def _set(self, name: str, value: float) -> list[Outgoing]:
        index = self._index.get(name)
        if index is None:
            return [statustext(f"unknown param {name}", component=self._comp)]
        spec = self._specs[index]
        if spec.accepts(value):
            self._values[index] = _f32(value)
            if self._on_set is not None:
                self._on_set(name, self._values[index])
            return [self._value(index)]
        return [self._value(index), statustext(f"{name}: refused {value:g}", component=self._comp)]

    def _value(self, index: int) -> Outgoing:
        return Outgoing(
            name="param_value",
            component=self._comp,
            fields={
                "param_id": self._specs[index].name.encode(),
                "param_value": self._values[index],
                "param_type": REAL32,
                "param_count": len(self._specs),
                "param_index": index,
            },
        )


def _f32(value: float) -> float:
    # Store what the wire carries, so a read-back equals the value the GCS will see.
    return float(struct.unpack("<f", struct.pack("<f", value))[0])


def text_field(raw: object) -> str:
    """A char[] field (param_id, NAMED_VALUE name) as text: bytes decoded, cut at the NUL."""
    if isinstance(raw, bytes):
        raw = raw.decode("ascii", "replace")
    return str(raw).split("\x00", 1)[0]
