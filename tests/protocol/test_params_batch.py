"""ParamSetBatch: every PARAM_SET at once, echoes in any order, only the unconfirmed re-sent."""

from __future__ import annotations

import pytest

from ferry_gcs.errors import LinkTimeout, ProtocolViolation
from ferry_gcs.mavlink.machine import Timeouts
from ferry_gcs.mavlink.messages import ParamSet, ParamValue, Target
from ferry_gcs.mavlink.params import ParamRefused, ParamSetBatch, as_real32
from protocol.peer import vmsg

NODE = Target(system=1, component=25)
POLICY = {"P_TARGET": 0.7, "RT_DB": -12.5, "SIGMA": 0.2, "PHI": 1.0}


def _echo(name: str, value: float, *, src: tuple[int, int] = (1, 25)) -> ParamValue:
    return vmsg(
        ParamValue,
        src=src,
        param_id=name,
        param_value=as_real32(value),
        param_type=9,
        param_count=4,
        param_index=0,
    )


def _names(out: list) -> list[str]:
    assert all(isinstance(m, ParamSet) and m.target_component == 25 for m in out)
    return [m.param_id for m in out]


def test_all_sets_go_at_once_and_echoes_confirm_them_in_any_order() -> None:
    machine = ParamSetBatch(POLICY, target=NODE)
    assert _names(machine.start()) == ["P_TARGET", "RT_DB", "SIGMA", "PHI"]
    for name in ("PHI", "P_TARGET", "SIGMA"):
        assert machine.on_message(_echo(name, POLICY[name])) == []
        assert not machine.done
    machine.on_message(_echo("RT_DB", -12.5))
    assert machine.done
    # Result in the order given, REAL32 values: 0.7 -> 0.699999988079071, 0.2 -> 0.200000003.
    assert list(machine.result) == ["P_TARGET", "RT_DB", "SIGMA", "PHI"]
    assert (
        machine.result["P_TARGET"] == as_real32(0.7) == pytest.approx(0.699999988079071, abs=1e-15)
    )
    assert machine.result["SIGMA"] == as_real32(0.2) != 0.2


def test_a_timeout_resends_only_the_unconfirmed_sets() -> None:
    machine = ParamSetBatch(POLICY, target=NODE, timeouts=Timeouts(max_retries=2))
    machine.start()
    machine.on_message(_echo("RT_DB", -12.5))
    machine.on_message(_echo("PHI", 1.0))
    assert _names(machine.on_timeout()) == ["P_TARGET", "SIGMA"]
    machine.on_message(_echo("SIGMA", 0.2))  # progress: the retry count starts again
    assert machine.retries == 0
    assert _names(machine.on_timeout()) == ["P_TARGET"]
    assert _names(machine.on_timeout()) == ["P_TARGET"]
    with pytest.raises(LinkTimeout, match=r"echo of P_TARGET: no answer from 1/25 after 2 "):
        machine.on_timeout()


def test_a_differing_echo_is_a_refusal_naming_the_param() -> None:
    machine = ParamSetBatch({"P_TARGET": 1.5, "PHI": 2.0}, target=NODE)
    machine.start()
    machine.on_message(_echo("PHI", 2.0))
    with pytest.raises(
        ParamRefused,
        match=r"param P_TARGET on component 25: set 1.5, "
        r"component kept 0.25",
    ):
        machine.on_message(_echo("P_TARGET", 0.25))


def test_other_components_unknown_names_and_repeats_are_ignored() -> None:
    machine = ParamSetBatch({"SIGMA": 0.2, "PHI": 1.0}, target=NODE)
    machine.start()
    assert machine.on_message(_echo("SIGMA", 0.9, src=(1, 26))) == []  # another node
    assert machine.on_message(_echo("RT_DB", 3.0)) == []  # not being set
    machine.on_message(_echo("SIGMA", 0.2))
    # A later, different echo of a confirmed param is not this transaction's business.
    assert machine.on_message(_echo("SIGMA", 0.5)) == []
    assert not machine.done
    machine.on_message(_echo("PHI", 1.0))
    assert machine.result == {"SIGMA": as_real32(0.2), "PHI": 1.0}


def test_empty_batch_is_done_at_once_and_bad_values_are_refused_up_front() -> None:
    machine = ParamSetBatch({}, target=NODE)
    assert machine.start() == [] and machine.result == {}
    with pytest.raises(ValueError, match="NaN"):
        ParamSetBatch({"PHI": float("nan")}, target=NODE)
    with pytest.raises(ValueError, match=r"1..16 ASCII"):
        ParamSetBatch({"A_NAME_LONGER_THAN_16": 1.0}, target=NODE)


def test_an_echo_of_another_param_type_is_refused() -> None:
    # An INT32 (6) echo: its param_value carries the integer's bytes, not our REAL32 value.
    machine = ParamSetBatch({"TOUR_ID": 7.0}, target=Target(system=1, component=191))
    machine.start()
    int32_echo = vmsg(
        ParamValue,
        src=(1, 191),
        param_id="TOUR_ID",
        param_value=7.0,
        param_type=6,
        param_count=1,
        param_index=0,
    )
    with pytest.raises(
        ProtocolViolation,
        match=r"param TOUR_ID on component 191: echoed with "
        r"param_type 6, not REAL32 \(9\): refused",
    ):
        machine.on_message(int32_echo)
    assert not machine.done
