"""Sans-I/O tour-report collection: FERRY_TOUR_REPORT_REQUEST -> SUMMARY + n NODE -> ACK.

The ferry radio (component 191) sends the report when a tour ends and re-sends it every second
and on request until it gets FERRY_TOUR_REPORT_ACK(tour_id). Records of other tours and
bit-identical duplicates (the re-sends) are ignored, a duplicate that differs is a
``ProtocolViolation``; records carrying another nonce than the attempt's are never assembled
(an earlier attempt's report, a replay); NODE records may arrive before their SUMMARY. A
SUMMARY with node_count 0 and flags 0 means "unknown or unfinished tour": the machine keeps
asking and, when the retries run out, says so in its ``LinkTimeout``.
"""

from __future__ import annotations

from ferry_gcs.errors import ProtocolViolation
from ferry_gcs.learning.trial import NodeReport, TourReport
from ferry_gcs.mavlink.machine import GCS, Machine, Timeouts
from ferry_gcs.mavlink.messages import (
    FerryTourNode,
    FerryTourReportAck,
    FerryTourReportRequest,
    FerryTourSummary,
    Message,
    Target,
    same_record,
)

__all__ = [
    "FERRY_TOUR_FLAG_ABORTED",
    "FERRY_TOUR_FLAG_COMPLETE",
    "FERRY_TOUR_FLAG_FAILSAFE",
    "RADIO",
    "TourReportCollect",
    "tour_report",
]

FERRY_TOUR_FLAG_FAILSAFE = 1
FERRY_TOUR_FLAG_ABORTED = 2
FERRY_TOUR_FLAG_COMPLETE = 4
RADIO = Target(system=1, component=191)
"""The ferry radio's ids (wire contract)."""


def tour_report(summary: FerryTourSummary, nodes: dict[int, FerryTourNode]) -> TourReport:
    """The learner's record of a complete report; node order = the radio's node index."""
    return TourReport(
        tour_id=summary.tour_id,
        length_m=summary.length_m,
        duration_s=summary.duration_s,
        nodes=tuple(
            NodeReport(
                energy_j=n.energy_j,
                delivered_bits=n.delivered_bits,
                req_bits=n.req_bits,
                eligibility=(n.eligibility_p_target, n.eligibility_rt),
            )
            for n in (nodes[i] for i in range(summary.node_count))
        ),
        failsafe=bool(summary.flags & FERRY_TOUR_FLAG_FAILSAFE),
        aborted=bool(summary.flags & FERRY_TOUR_FLAG_ABORTED),
    )


def _same_or_conflict(what: str, name: str, kept: Message, again: Message) -> None:
    # A re-send repeats the record bit for bit; a record that changes its mind is a liar.
    if not same_record(again, kept):
        raise ProtocolViolation(
            f"{what}: two different {name} records for one attempt (conflicting duplicate): refused"
        )


class TourReportCollect(Machine[TourReport]):
    """Request, assemble and ACK the report of one tour; ``result`` is its ``TourReport``.

    After ``done``, ``summary`` holds the raw SUMMARY (``d_max_m``, the COMPLETE flag).
    """

    accepts = frozenset({FerryTourSummary, FerryTourNode})

    def __init__(
        self,
        tour_id: int,
        *,
        nonce: int | None = None,
        target: Target = RADIO,
        gcs: Target = GCS,
        timeouts: Timeouts | None = None,
    ) -> None:
        if not 0 <= tour_id <= 0xFFFFFFFF:
            raise ValueError(f"tour_id must fit uint32, got {tour_id}")
        super().__init__(
            target=target, gcs=gcs, timeouts=timeouts, what=f"report of tour {tour_id}"
        )
        self.tour_id = tour_id
        self.nonce = nonce
        """The attempt's nonce: records carrying another are not this attempt's (None: any)."""
        self.summary: FerryTourSummary | None = None
        self._nodes: dict[int, FerryTourNode] = {}
        self._not_ready = False
        self.stale = 0
        """Records of this tour id with another nonce (an earlier attempt's, or a replay)."""

    def start(self) -> list[Message]:
        """Send FERRY_TOUR_REPORT_REQUEST."""
        ask = FerryTourReportRequest(
            target_system=self.target.system,
            target_component=self.target.component,
            tour_id=self.tour_id,
        )
        return self._send([ask], wait_s=self.timeouts.ack_s)

    def on_message(self, msg: Message) -> list[Message]:
        """Keep the first SUMMARY and each node's first NODE; ACK once all are in."""
        if self.done or not self.relevant(msg) or getattr(msg, "tour_id", None) != self.tour_id:
            return []
        if isinstance(msg, FerryTourSummary) and msg.node_count == 0 and msg.flags == 0:
            self._not_ready = True  # no progress: the retries keep counting down
            return []
        if self.nonce is not None and getattr(msg, "nonce", None) != self.nonce:
            self.stale += 1  # not this attempt's record, however like it: never assembled
            return []
        if isinstance(msg, FerryTourSummary):
            if self.summary is not None:
                _same_or_conflict(self.what, "FERRY_TOUR_SUMMARY", self.summary, msg)
                return []
            self.summary = msg
        elif isinstance(msg, FerryTourNode):
            if msg.node_index in self._nodes:
                _same_or_conflict(
                    self.what, f"FERRY_TOUR_NODE {msg.node_index}", self._nodes[msg.node_index], msg
                )
                return []
            if not 0 <= msg.node_index < msg.node_count:
                raise self._error(
                    ProtocolViolation,
                    f"node_index {msg.node_index} outside node_count {msg.node_count}",
                )
            self._nodes[msg.node_index] = msg
        else:
            return []
        self._advance()
        return self._complete()

    def _complete(self) -> list[Message]:
        summary = self.summary
        if summary is None or len(self._nodes) < summary.node_count:
            return []
        stray = [
            i
            for i, n in self._nodes.items()
            if n.node_count != summary.node_count or i >= summary.node_count
        ]
        if stray:
            raise self._error(
                ProtocolViolation,
                f"node record {stray[0]} disagrees with the "
                f"summary's node_count {summary.node_count}",
            )
        ack = FerryTourReportAck(
            target_system=self.target.system,
            target_component=self.target.component,
            tour_id=self.tour_id,
        )
        return self._finish(tour_report(summary, self._nodes), [ack])

    def _waiting_for(self) -> str:
        if self.stale and self.summary is None:
            return (
                f"{self.stale} records of it carried another nonce than this attempt's "
                "(an earlier attempt's report, or a replay): refused"
            )
        if self._not_ready and self.summary is None:
            return "radio reports the tour unknown or unfinished"
        have = (
            "no summary"
            if self.summary is None
            else (f"{len(self._nodes)} of {self.summary.node_count} node records")
        )
        return f"incomplete ({have})"
