"""COMMAND_LONG / COMMAND_ACK matching, IN_PROGRESS, refusal and retries (sans-I/O)."""

from __future__ import annotations

import pytest

from ferry_gcs.errors import LinkTimeout
from ferry_gcs.mavlink import commands
from ferry_gcs.mavlink.machine import Timeouts
from ferry_gcs.mavlink.messages import CommandAck, CommandLong, Target
from protocol.peer import vmsg

AP = Target(system=1, component=1)


def test_builders_fill_the_contract_params() -> None:
    (arm,) = commands.arm(target=AP).start()
    assert (arm.command, arm.param1, arm.confirmation) == (400, 1.0, 0)
    (mode,) = commands.set_mode(target=AP).start()
    assert (mode.command, mode.param1, mode.param2) == (176, 1.0, 10.0)
    (start,) = commands.mission_start(target=AP).start()
    assert start.command == 300
    (interval,) = commands.set_message_interval(42, 0.5, target=AP).start()
    assert (interval.command, interval.param1, interval.param2) == (511, 42.0, 500000.0)
    (req,) = commands.request_message(242, target=AP).start()
    assert (req.command, req.param1) == (512, 242.0)


def test_ack_matching_in_progress_and_accept() -> None:
    machine = commands.arm(target=AP)
    machine.start()
    assert machine.on_message(vmsg(CommandAck, command=176, result=0)) == []  # other command
    assert machine.on_message(vmsg(CommandAck, src=(1, 191), command=400, result=0)) == []
    before = machine.progress
    machine.on_message(vmsg(CommandAck, command=400, result=5))  # IN_PROGRESS
    assert not machine.done and machine.progress == before + 1
    machine.on_message(vmsg(CommandAck, command=400, result=0))
    assert machine.done and machine.result == 0


def test_refusal_names_the_command() -> None:
    machine = commands.set_mode(target=AP)
    machine.start()
    with pytest.raises(
        commands.CommandRejected, match=r"set mode 10 \(MAV_CMD 176\): MAV_RESULT=2 DENIED"
    ):
        machine.on_message(vmsg(CommandAck, command=176, result=2))


def test_retries_count_confirmation_then_time_out() -> None:
    machine = commands.arm(target=AP, timeouts=Timeouts(ack_s=0.5, max_retries=3))
    machine.start()
    assert machine.timeout_s == 0.5
    resent = [machine.on_timeout() for _ in range(3)]
    assert [m.confirmation for (m,) in resent] == [1, 2, 3]
    assert all(isinstance(m, CommandLong) and m.command == 400 for (m,) in resent)
    with pytest.raises(LinkTimeout, match="arm"):
        machine.on_timeout()
