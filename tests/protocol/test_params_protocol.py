"""Param fetch-all and read-by-name (sans-I/O); sets are in test_params_batch.py."""

from __future__ import annotations

from ferry_gcs.mavlink.messages import (
    ParamRequestList,
    ParamRequestRead,
    ParamValue,
    Target,
)
from ferry_gcs.mavlink.params import (
    ParamFetchAll,
    ParamRead,
    as_real32,
)
from protocol.peer import vmsg

NODE = Target(system=1, component=25)


def _echo(name: str, value: float, *, src=(1, 25), index: int = 0, count: int = 4):
    return vmsg(
        ParamValue,
        src=src,
        param_id=name,
        param_value=as_real32(value),
        param_type=9,
        param_count=count,
        param_index=index,
    )


def test_fetch_all_rereads_missing_indices() -> None:
    machine = ParamFetchAll(target=NODE)
    (ask,) = machine.start()
    assert isinstance(ask, ParamRequestList)
    names = ["P_TARGET", "RT_DB", "SIGMA", "PHI"]
    values = [1.0, -30.0, 0.2, 1.0]
    for i in (0, 2, 3):  # index 1 lost
        machine.on_message(_echo(names[i], values[i], index=i))
    machine.on_message(_echo(names[2], values[2], index=2))  # duplicate
    (reread,) = machine.on_timeout()
    assert isinstance(reread, ParamRequestRead) and reread.param_index == 1
    machine.on_message(_echo("RT_DB", -30.0, index=1))
    assert list(machine.result) == names
    assert machine.result["SIGMA"] == as_real32(0.2)


def test_read_by_name() -> None:
    machine = ParamRead("NODE_COUNT", target=Target(system=1, component=191))
    (ask,) = machine.start()
    assert ask.param_id == "NODE_COUNT" and ask.param_index == -1
    assert machine.on_message(_echo("TOUR_ID", 3.0, src=(1, 191))) == []
    machine.on_message(_echo("NODE_COUNT", 5.0, src=(1, 191)))
    assert machine.result == 5.0
