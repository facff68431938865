"""The ferry radio echoes the GCS's per-attempt nonce (NONCE_HI·2^24 + NONCE_LO) in its report."""

from __future__ import annotations

import numpy as np

from sitl_sim.core.problems import generate_problem
from sitl_sim.vehicle.radio import FerryRadio, RadioNodeReport, RadioTourReport
from tests.sitl.test_companion import GCS, Clock, msg


def _set(radio: FerryRadio, name: str, value: float) -> float:
    out = radio.on_message(
        msg(
            "param_set",
            GCS,
            target_system=1,
            target_component=191,
            param_id=name.encode(),
            param_value=value,
            param_type=9,
        )
    )
    (echo,) = [o for o in out if o.name == "param_value"]
    return float(echo.fields["param_value"])


def _report(tour_id: int) -> RadioTourReport:
    node = RadioNodeReport(
        energy_j=12.5,
        delivered_bits=20.0,
        req_bits=20.0,
        eligibility_p_target=0.25,
        eligibility_rt=-0.5,
    )
    return RadioTourReport(
        tour_id=tour_id, length_m=59.5, duration_s=59.5, d_max_m=np.inf, flags=4, nodes=(node,)
    )


def test_every_record_of_a_report_carries_the_attempts_nonce() -> None:
    world = generate_problem("single-node", rng=np.random.default_rng(1)).world
    radio = FerryRadio(world, clock=Clock())
    assert radio.nonce() == 0
    assert _set(radio, "NONCE_HI", 0xFEDCBA) == 0xFEDCBA
    assert _set(radio, "NONCE_LO", 0x987654) == 0x987654
    assert _set(radio, "NONCE_LO", 2.0**24) == 0x987654  # out of range: the old value echoed
    assert _set(radio, "TOUR_ID", 3.0) == 3.0
    sent = radio.finish(_report(3))
    assert [o.name for o in sent] == ["ferry_tour_summary", "ferry_tour_node"]
    assert {o.fields["nonce"] for o in sent} == {0xFEDCBA987654}
    # The tour flown again under a new nonce: its report (and every re-send) echoes the new one.
    _set(radio, "NONCE_LO", 1.0)
    radio.finish(_report(3))
    again = radio.on_message(
        msg("ferry_tour_report_request", GCS, target_system=1, target_component=191, tour_id=3)
    )
    assert {o.fields["nonce"] for o in again} == {0xFEDCBA000001}
    # An unknown tour: "not ready", no nonce.
    (unknown,) = radio.on_message(
        msg("ferry_tour_report_request", GCS, target_system=1, target_component=191, tour_id=9)
    )
    assert unknown.fields["node_count"] == 0 and unknown.fields["nonce"] == 0
