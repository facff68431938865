"""What a sans-I/O component asks the run loop to send: a pymavlink ``*_send`` name and its fields.

Components (mission server, parameter tables, autopilot, ferry radio) never touch a socket or a
pymavlink encoder. They return ``Outgoing`` records; ``sitl_sim.vehicle.link`` turns each into
``getattr(encoder_of(component), name + "_send")(**fields)``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

__all__ = ["Outgoing", "Source", "statustext"]

Source = tuple[int, int]
"""(system id, component id) of a peer."""


@dataclass(frozen=True, slots=True, kw_only=True)
class Outgoing:
    """One message to send: ``name`` is the pymavlink method stem (``"mission_ack"``)."""

    name: str
    fields: dict[str, Any] = field(default_factory=dict)
    component: int = 1
    """Our component id that sends it (1 autopilot, 191 radio, 25+j node j)."""


def statustext(text: str, *, severity: int = 4, component: int = 1) -> Outgoing:
    """A STATUSTEXT (severity 4 = WARNING) explaining a refusal; text cut to the 50-byte field."""
    return Outgoing(
        name="statustext",
        component=component,
        fields={"severity": severity, "text": text.encode()[:50]},
    )
