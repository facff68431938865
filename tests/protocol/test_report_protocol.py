"""Tour-report collection: assembly with duplicates, other tours interleaved, and not-ready."""

from __future__ import annotations

import pytest

from ferry_gcs.errors import LinkTimeout, ProtocolViolation
from ferry_gcs.learning.trial import NodeReport
from ferry_gcs.mavlink.messages import (
    FerryTourNode,
    FerryTourReportAck,
    FerryTourReportRequest,
    FerryTourSummary,
)
from ferry_gcs.mavlink.report import TourReportCollect
from protocol.peer import vmsg

RADIO = (1, 191)


def summary(tour_id: int, *, n: int = 3, flags: int = 4, length_m: float = 58.25, nonce: int = 0):
    return vmsg(
        FerryTourSummary,
        src=RADIO,
        tour_id=tour_id,
        length_m=length_m,
        duration_s=length_m / 1.0,
        d_max_m=-1.0,
        flags=flags,
        node_count=n,
        nonce=nonce,
    )


def node(tour_id: int, j: int, *, n: int = 3, nonce: int = 0, energy_j: float | None = None):
    return vmsg(
        FerryTourNode,
        src=RADIO,
        tour_id=tour_id,
        node_index=j,
        node_count=n,
        node_component=25 + j,
        energy_j=1000.0 * (j + 1) + 0.125 if energy_j is None else energy_j,
        delivered_bits=20.0,
        req_bits=20.0,
        eligibility_p_target=-0.5 * j,
        eligibility_rt=0.25 + j,
        nonce=nonce,
    )


def test_assembles_in_radio_node_order_despite_duplicates_and_other_tours() -> None:
    machine = TourReportCollect(7)
    (ask,) = machine.start()
    assert isinstance(ask, FerryTourReportRequest) and ask.tour_id == 7
    assert ask.target_component == 191
    stream = [
        node(7, 2),
        summary(6, flags=1),
        node(6, 0),
        summary(7),
        node(7, 2),
        summary(7),
        node(6, 1),
        node(7, 0),
        node(8, 1),
    ]
    out = []
    for m in stream:
        out += machine.on_message(m)
    assert out == [] and not machine.done
    out = machine.on_message(node(7, 1))
    assert out == [vmsg(FerryTourReportAck, src=(0, 0), to=RADIO, tour_id=7)]
    report = machine.result
    assert report.tour_id == 7 and report.length_m == 58.25
    assert not report.failsafe and not report.aborted
    assert report.nodes[1] == NodeReport(
        energy_j=2000.125, delivered_bits=20.0, req_bits=20.0, eligibility=(-0.5, 1.25)
    )
    assert [n.energy_j for n in report.nodes] == [1000.125, 2000.125, 3000.125]
    assert machine.on_message(node(7, 1)) == []  # done: nothing more is sent


@pytest.mark.parametrize("liar", [summary(7, length_m=999.0), node(7, 1, energy_j=0.5)])
def test_a_duplicate_that_differs_is_refused(liar: FerryTourNode | FerryTourSummary) -> None:
    machine = TourReportCollect(7)
    machine.start()
    machine.on_message(summary(7))
    machine.on_message(node(7, 1))
    with pytest.raises(
        ProtocolViolation,
        match=r"report of tour 7: two different "
        r"FERRY_TOUR_(SUMMARY|NODE 1) records for one "
        r"attempt \(conflicting duplicate\): refused",
    ):
        machine.on_message(liar)


def test_records_with_another_nonce_are_never_assembled() -> None:
    nonce = 0xABCDEF123456
    machine = TourReportCollect(7, nonce=nonce)
    machine.start()
    # An earlier attempt's report of the same tour (another nonce), bit for bit: ignored.
    for m in [summary(7, nonce=5), node(7, 0, nonce=5), node(7, 1, nonce=5), node(7, 2, nonce=5)]:
        assert machine.on_message(m) == []
    assert not machine.done and machine.stale == 4
    for j in range(3):
        machine.on_message(node(7, j, nonce=nonce))
    out = machine.on_message(summary(7, nonce=nonce))
    assert machine.done and len(out) == 1 and machine.result.length_m == 58.25


def test_only_stale_records_time_out_saying_so() -> None:
    machine = TourReportCollect(7, nonce=99)
    machine.start()
    machine.on_message(summary(7, nonce=98))
    with pytest.raises(
        LinkTimeout,
        match="1 records of it carried another nonce than this "
        r"attempt's \(an earlier attempt's report, or a "
        r"replay\): refused",
    ):
        for _ in range(10):
            machine.on_timeout()


def test_flags_map_to_failsafe_and_aborted() -> None:
    machine = TourReportCollect(1)
    machine.start()
    machine.on_message(summary(1, n=1, flags=1 | 2))
    machine.on_message(node(1, 0, n=1))
    assert machine.result.failsafe and machine.result.aborted


def test_not_ready_summary_keeps_asking_then_says_so() -> None:
    machine = TourReportCollect(12)
    machine.start()
    for _ in range(5):
        assert machine.on_message(summary(12, n=0, flags=0)) == []
        (again,) = machine.on_timeout()
        assert isinstance(again, FerryTourReportRequest) and again.tour_id == 12
    with pytest.raises(
        LinkTimeout, match="report of tour 12: radio reports the tour unknown or unfinished"
    ):
        machine.on_timeout()


def test_partial_report_timeout_says_what_is_missing() -> None:
    machine = TourReportCollect(2)
    machine.start()
    machine.on_message(summary(2))
    machine.on_message(node(2, 0))
    for _ in range(5):
        machine.on_timeout()
    with pytest.raises(LinkTimeout, match=r"incomplete \(1 of 3 node records\)"):
        machine.on_timeout()


def test_inconsistent_records_are_violations() -> None:
    machine = TourReportCollect(3)
    machine.start()
    with pytest.raises(ProtocolViolation, match="node_index 3 outside"):
        machine.on_message(node(3, 3))
    machine = TourReportCollect(3)
    machine.start()
    machine.on_message(node(3, 0, n=1))
    machine.on_message(node(3, 1, n=2))
    with pytest.raises(ProtocolViolation, match="disagrees"):
        machine.on_message(summary(3, n=2))


def test_records_from_other_components_are_ignored() -> None:
    machine = TourReportCollect(4)
    machine.start()
    machine.on_message(
        vmsg(
            FerryTourSummary,
            src=(1, 1),
            tour_id=4,
            length_m=1.0,
            duration_s=1.0,
            d_max_m=-1.0,
            flags=4,
            node_count=0,
        )
    )
    assert not machine.done


def test_a_nan_record_resent_is_a_resend_not_a_conflict() -> None:
    # NaN != NaN, but the same bytes again are a re-send: the report's value check (not a
    # conflict) is what refuses it later, with the reason that names the NaN.
    machine = TourReportCollect(7)
    machine.start()
    machine.on_message(summary(7, n=1))
    machine.on_message(node(7, 0, n=1, energy_j=float("nan")))
    assert machine.done
    fresh = TourReportCollect(7)
    fresh.start()
    fresh.on_message(node(7, 0, n=1, energy_j=float("nan")))
    assert fresh.on_message(node(7, 0, n=1, energy_j=float("nan"))) == []
