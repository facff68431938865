"""pymavlink message objects <-> the ``messages`` records: the one place the two meet.

Field names of the records are pymavlink's, so the conversion is mechanical: encode with
``mav.<name>_encode(**fields)``, decode by reading the same attributes. Message types the
ground station has no record for decode to ``None`` (they are still logged to the tlog).
"""

from __future__ import annotations

from dataclasses import fields
from typing import Any

from ferry_gcs.mavlink.messages import BY_NAME, Message, wire_fields

__all__ = ["from_pymavlink", "to_pymavlink"]

_TEXT_FIELDS = ("param_id", "text", "node_id")
"""char[] fields: ``str`` in our records, ``bytes`` for pymavlink's encoders."""


def to_pymavlink(mav: Any, msg: Message) -> Any:
    """Encode ``msg`` with the pymavlink ``MAVLink`` object ``mav`` (not yet sent)."""
    kwargs = wire_fields(msg)
    for name in _TEXT_FIELDS:
        text = kwargs.get(name)
        if isinstance(text, str):
            kwargs[name] = text.encode("ascii")
    encode = getattr(mav, f"{msg.NAME.lower()}_encode")
    return encode(**kwargs)


def from_pymavlink(raw: Any) -> Message | None:
    """The record for a received pymavlink message, with its source ids; None if not ours."""
    cls = BY_NAME.get(raw.get_type())
    if cls is None:
        return None
    kwargs = {
        f.name: getattr(raw, f.name)
        for f in fields(cls)
        if f.name not in ("src_system", "src_component")
    }
    for name in _TEXT_FIELDS:
        if isinstance(kwargs.get(name), bytes):
            kwargs[name] = kwargs[name].split(b"\0", 1)[0].decode("ascii", errors="replace")
    return cls(src_system=raw.get_srcSystem(), src_component=raw.get_srcComponent(), **kwargs)
