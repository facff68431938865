"""The FerryError hierarchy: every error ferry_gcs raises on purpose."""

from __future__ import annotations

__all__ = [
    "ConfigError",
    "FerryError",
    "LinkError",
    "LinkTimeout",
    "MissionRejected",
    "NodeMapError",
    "ProtocolViolation",
]


class FerryError(Exception):
    """Root of every error ferry_gcs raises on purpose."""


class ConfigError(FerryError):
    """A mission/world/learner file is invalid; the message reads ``FILE: dotted.path: problem``."""


class NodeMapError(ConfigError):
    """The mission's nodes and the vehicle's node components do not match one to one by id.

    A ``ConfigError`` (exit 2): the mission (or the vehicle's field) is wrong, not the link.
    """


class LinkError(FerryError):
    """Anything between us and the autopilot.

    ``step`` names the transaction or tour step that failed (a machine's ``what``, or
    ``fly_tour``'s step such as "mission upload"); None when no step was named.
    """

    def __init__(self, message: str, *, step: str | None = None) -> None:
        super().__init__(message)
        self.step = step


class LinkTimeout(LinkError):
    """No reply within the timeout after the last retry."""


class ProtocolViolation(LinkError):
    """The vehicle broke the mission protocol."""


class MissionRejected(LinkError):
    """The vehicle answered with an error MISSION_ACK (a MAV_MISSION_RESULT) at some stage."""

    def __init__(self, result: int, stage: str) -> None:
        super().__init__(f"{stage}: MAV_MISSION_RESULT={result}", step=stage)
        self.result = result
        self.stage = stage
