"""Param set with echo confirmation, refusal, fetch-all and read-by-name (sans-I/O)."""

from __future__ import annotations

import pytest

from ferry_gcs.errors import LinkTimeout
from ferry_gcs.mavlink.machine import Timeouts
from ferry_gcs.mavlink.messages import (
    ParamRequestList,
    ParamRequestRead,
    ParamSet,
    ParamValue,
    Target,
)
from ferry_gcs.mavlink.params import (
    ParamFetchAll,
    ParamRead,
    ParamRefused,
    ParamSetTransaction,
    as_real32,
)
from protocol.peer import vmsg

NODE = Target(system=1, component=25)


def _echo(name: str, value: float, *, src=(1, 25), index: int = 0, count: int = 4):
    return vmsg(ParamValue, src=src, param_id=name, param_value=as_real32(value), param_type=9,
                param_count=count, param_index=index)


def test_set_is_sequential_and_confirmed_by_echo() -> None:
    machine = ParamSetTransaction({"P_TARGET": 0.7, "RT_DB": -30.0}, target=NODE)
    (first,) = machine.start()
    assert isinstance(first, ParamSet) and (first.param_id, first.param_value) == ("P_TARGET", 0.7)
    assert first.param_type == 9 and first.target_component == 25
    (second,) = machine.on_message(_echo("P_TARGET", 0.7))
    assert second.param_id == "RT_DB"
    assert machine.on_message(_echo("RT_DB", -30.0)) == []
    # 0.7 travels as REAL32: 0.699999988079071 is the confirmed value.
    assert machine.result == {"P_TARGET": pytest.approx(0.699999988079071, abs=1e-15),
                              "RT_DB": -30.0}


def test_refused_set_names_the_param() -> None:
    machine = ParamSetTransaction({"P_TARGET": 1.5}, target=NODE)
    machine.start()
    with pytest.raises(ParamRefused, match=r"param P_TARGET on component 25: set 1.5, "
                                           r"component kept 0.25") as err:
        machine.on_message(_echo("P_TARGET", 0.25))
    assert err.value.echoed == 0.25 and err.value.name == "P_TARGET"


def test_echoes_of_other_params_and_components_are_ignored() -> None:
    machine = ParamSetTransaction({"SIGMA": 0.2}, target=NODE)
    machine.start()
    assert machine.on_message(_echo("PHI", 1.0)) == []
    assert machine.on_message(_echo("SIGMA", 0.9, src=(1, 26))) == []  # node 1, not node 0
    assert not machine.done
    machine.on_message(_echo("SIGMA", 0.2))
    assert machine.done


def test_lost_echo_resends_the_same_set_then_times_out_naming_it() -> None:
    machine = ParamSetTransaction({"PHI": 2.0}, target=NODE, timeouts=Timeouts(max_retries=3))
    first = machine.start()
    resent = [machine.on_timeout() for _ in range(3)]
    assert all(r == first for r in resent)
    with pytest.raises(LinkTimeout, match=r"echo of PHI.*after 3 retries"):
        machine.on_timeout()


def test_empty_set_is_done_at_once_and_nan_refused() -> None:
    machine = ParamSetTransaction({}, target=NODE)
    assert machine.start() == [] and machine.result == {}
    with pytest.raises(ValueError, match="NaN"):
        ParamSetTransaction({"PHI": float("nan")}, target=NODE)
    with pytest.raises(ValueError, match=r"1..16 ASCII"):
        ParamSetTransaction({"A_NAME_LONGER_THAN_16": 1.0}, target=NODE)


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
