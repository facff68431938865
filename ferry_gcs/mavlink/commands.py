"""COMMAND_LONG with COMMAND_ACK matching and retries (sans-I/O), plus the commands a tour needs.

The command is re-sent with ``confirmation`` counting up (spec) until a COMMAND_ACK for the
same command id arrives from the target. MAV_RESULT_IN_PROGRESS holds the transaction open (and
re-arms the wait); any result other than ACCEPTED raises ``CommandRejected``.
"""

from __future__ import annotations

from dataclasses import replace

from ferry_gcs.errors import LinkError
from ferry_gcs.mavlink.flavour import Flavour, FlightMode, do_set_mode_params
from ferry_gcs.mavlink.machine import GCS, Machine, Timeouts
from ferry_gcs.mavlink.messages import CommandAck, CommandLong, Message, Target

__all__ = [
    "MAV_CMD_COMPONENT_ARM_DISARM",
    "MAV_CMD_DO_SET_MISSION_CURRENT",
    "MAV_CMD_DO_SET_MODE",
    "MAV_CMD_MISSION_START",
    "MAV_CMD_REQUEST_MESSAGE",
    "MAV_CMD_SET_MESSAGE_INTERVAL",
    "PLANE_MODE_AUTO",
    "PLANE_MODE_LOITER",
    "CommandRejected",
    "CommandTransaction",
    "arm",
    "mission_start",
    "request_message",
    "set_flight_mode",
    "set_message_interval",
    "set_mode",
]

MAV_CMD_DO_SET_MODE = 176
MAV_CMD_DO_SET_MISSION_CURRENT = 224
MAV_CMD_MISSION_START = 300
MAV_CMD_COMPONENT_ARM_DISARM = 400
MAV_CMD_SET_MESSAGE_INTERVAL = 511
MAV_CMD_REQUEST_MESSAGE = 512
MAV_RESULT_ACCEPTED = 0
MAV_RESULT_IN_PROGRESS = 5
MAV_MODE_FLAG_CUSTOM_MODE_ENABLED = 1
PLANE_MODE_AUTO = 10
"""ArduPlane custom mode number of AUTO (pymavlink ``mode_mapping_apm``)."""
PLANE_MODE_LOITER = 12
"""ArduPlane custom mode number of LOITER (pymavlink ``mode_mapping_apm``)."""

_RESULT_NAMES = {
    0: "ACCEPTED",
    1: "TEMPORARILY_REJECTED",
    2: "DENIED",
    3: "UNSUPPORTED",
    4: "FAILED",
    5: "IN_PROGRESS",
    6: "CANCELLED",
}


class CommandRejected(LinkError):
    """The vehicle answered a COMMAND_LONG with a MAV_RESULT other than ACCEPTED."""

    def __init__(self, command: int, result: int, what: str) -> None:
        name = _RESULT_NAMES.get(result, "?")
        super().__init__(f"{what} (MAV_CMD {command}): MAV_RESULT={result} {name}", step=what)
        self.command = command
        self.result = result


class CommandTransaction(Machine[int]):
    """One COMMAND_LONG until its COMMAND_ACK; ``result`` is the MAV_RESULT (always ACCEPTED)."""

    accepts = frozenset({CommandAck})

    def __init__(
        self,
        command: int,
        params: tuple[float, ...] = (),
        *,
        target: Target,
        gcs: Target = GCS,
        timeouts: Timeouts | None = None,
        what: str | None = None,
    ) -> None:
        if len(params) > 7:
            raise ValueError(f"COMMAND_LONG has 7 params, got {len(params)}")
        super().__init__(
            target=target, gcs=gcs, timeouts=timeouts, what=what or f"command {command}"
        )
        self.command = command
        p = tuple(float(v) for v in params) + (0.0,) * (7 - len(params))
        self._message = CommandLong(
            target_system=target.system,
            target_component=target.component,
            command=command,
            param1=p[0],
            param2=p[1],
            param3=p[2],
            param4=p[3],
            param5=p[4],
            param6=p[5],
            param7=p[6],
        )

    def start(self) -> list[Message]:
        """Send the command (confirmation 0)."""
        return self._send([self._message], wait_s=self.timeouts.ack_s)

    def on_message(self, msg: Message) -> list[Message]:
        """Match the COMMAND_ACK for our command id; raise ``CommandRejected`` on a refusal."""
        if self.done or not isinstance(msg, CommandAck) or not self.relevant(msg):
            return []
        if msg.command != self.command:
            return []
        if msg.result == MAV_RESULT_ACCEPTED:
            return self._finish(msg.result)
        if msg.result == MAV_RESULT_IN_PROGRESS:
            # Still working on it: keep waiting without re-sending (re-arms the wait).
            self._advance()
            return []
        raise CommandRejected(self.command, msg.result, self.what)

    def on_timeout(self) -> list[Message]:
        """Re-send with the confirmation field counting the re-sends (spec)."""
        out = super().on_timeout()
        return [
            replace(m, confirmation=min(self.retries, 255)) if isinstance(m, CommandLong) else m
            for m in out
        ]


def arm(*, target: Target, timeouts: Timeouts | None = None) -> CommandTransaction:
    """MAV_CMD_COMPONENT_ARM_DISARM (400), param1 = 1."""
    return CommandTransaction(
        MAV_CMD_COMPONENT_ARM_DISARM, (1.0,), target=target, timeouts=timeouts, what="arm"
    )


def set_mode(
    custom_mode: int = PLANE_MODE_AUTO, *, target: Target, timeouts: Timeouts | None = None
) -> CommandTransaction:
    """MAV_CMD_DO_SET_MODE (176): param1 = custom-mode flag, param2 = mode (AUTO 10)."""
    return CommandTransaction(
        MAV_CMD_DO_SET_MODE,
        (float(MAV_MODE_FLAG_CUSTOM_MODE_ENABLED), float(custom_mode)),
        target=target,
        timeouts=timeouts,
        what=f"set mode {custom_mode}",
    )


def set_flight_mode(
    mode: FlightMode, flavour: Flavour, *, target: Target, timeouts: Timeouts | None = None
) -> CommandTransaction:
    """MAV_CMD_DO_SET_MODE (176) for ``mode`` in ``flavour``'s encoding.

    ArduPlane: (1, 10 AUTO | 12 LOITER, 0); PX4: (1, main 4 AUTO, sub 4 MISSION | 3 LOITER).
    """
    params = do_set_mode_params(flavour, mode)
    label = (
        f"{params[1]:g}"
        if flavour is Flavour.ARDUPILOT
        else f"{params[1]:g}/{params[2]:g} (PX4 main/sub)"
    )
    return CommandTransaction(
        MAV_CMD_DO_SET_MODE, params, target=target, timeouts=timeouts, what=f"set mode {label}"
    )


def mission_start(*, target: Target, timeouts: Timeouts | None = None) -> CommandTransaction:
    """MAV_CMD_MISSION_START (300) with first = last = 0 (the whole mission)."""
    return CommandTransaction(
        MAV_CMD_MISSION_START, (0.0, 0.0), target=target, timeouts=timeouts, what="mission start"
    )


def request_message(
    message_id: int, *, target: Target, timeouts: Timeouts | None = None
) -> CommandTransaction:
    """MAV_CMD_REQUEST_MESSAGE (512): ask for one message by id (param1)."""
    return CommandTransaction(
        MAV_CMD_REQUEST_MESSAGE,
        (float(message_id),),
        target=target,
        timeouts=timeouts,
        what=f"request message {message_id}",
    )


def set_message_interval(
    message_id: int, interval_s: float, *, target: Target, timeouts: Timeouts | None = None
) -> CommandTransaction:
    """MAV_CMD_SET_MESSAGE_INTERVAL (511): param2 is the interval [µs], -1 disables."""
    interval_us = -1.0 if interval_s < 0 else interval_s * 1e6
    return CommandTransaction(
        MAV_CMD_SET_MESSAGE_INTERVAL,
        (float(message_id), interval_us),
        target=target,
        timeouts=timeouts,
        what=f"set interval of message {message_id}",
    )
