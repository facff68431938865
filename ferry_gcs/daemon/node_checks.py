"""Cross-checks of what the vehicle says about its nodes against the node map (untrusted peer).

- ``ReportComponents``: every FERRY_TOUR_NODE of a tour carries ``node_component``, the
  component the radio believes is behind that radio node index. A record whose component is
  not the one the map sent that node's params to means the params and the credited energy
  belong to different nodes: the report is not learned from (``LinkError``, the attempt is
  retried like any other fault). ``TourReport`` keeps no components, so the records are read
  as they arrive (``Vehicle.on_report_node``, as ``flight.HeartbeatWatch`` hears heartbeats).
  The same records refuse an attempt whose records of one node differ (a conflicting
  duplicate), also when the second came after the report was assembled.
- ``req_mismatches``: FERRY_NODE_INFO's ``req_bits`` is the node's own requirement, which is
  informative: the radio is told the mission's (REQi) before every tour, and that is what the
  tour is judged by. A difference is a one-line warning at session start, not an error.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from ferry_gcs.config import MissionSpec
from ferry_gcs.daemon.tour_setup import NodeMap
from ferry_gcs.errors import LinkError
from ferry_gcs.mavlink.messages import FerryTourNode, same_record
from ferry_gcs.mavlink.nodes import NodeDirectory
from ferry_gcs.mavlink.params import as_real32

if TYPE_CHECKING:
    from ferry_gcs.daemon.vehicle import Vehicle

__all__ = ["ReportComponents", "req_mismatches", "req_warning"]


class ReportComponents:
    """The ``node_component`` of each FERRY_TOUR_NODE the radio sent since ``reset``.

    Parameters
    ----------
    vehicle : Vehicle
        Its ``on_report_node`` hands over the radio's records; a vehicle without a link to
        hear them on (``on_report_node`` returns False) is not checked.
    """

    def __init__(self, vehicle: Vehicle) -> None:
        self._seen: dict[tuple[int, int], set[int]] = {}
        """(tour_id, node_index) -> every node_component a record of it carried."""
        self._records: dict[tuple[int, int, int], FerryTourNode] = {}
        """(tour_id, nonce, node_index) -> the first record of it."""
        self._conflicts: set[tuple[int, int, int]] = set()
        self.attached = vehicle.on_report_node(self._on_record)

    def _on_record(self, msg: FerryTourNode) -> None:
        self._seen.setdefault((msg.tour_id, msg.node_index), set()).add(msg.node_component)
        key = (msg.tour_id, msg.nonce, msg.node_index)
        if not same_record(self._records.setdefault(key, msg), msg):
            self._conflicts.add(key)

    def reset(self) -> None:
        """Forget earlier records (called when the attempt's tour starts)."""
        self._seen = {}
        self._records = {}
        self._conflicts = set()

    def check(
        self, tour_id: int, nodes: NodeMap, node_ids: tuple[str, ...], *, nonce: int | None = None
    ) -> None:
        """``LinkError`` if a record of ``tour_id`` names another component than the map, or
        if two records of one node of one attempt (``nonce``; None: any) differ.

        Every record counts, not just the one the report was assembled from: a radio that
        changes its mind within one tour is not believed either (a re-send repeats a record
        bit for bit; a conflicting duplicate after the report was assembled is refused here).
        """
        expected = {
            r: (c, node_ids[j] if j < len(node_ids) else f"#{j}")
            for j, (c, r) in enumerate(zip(nodes.components, nodes.radio_index, strict=True))
        }
        for (tour, index), components in sorted(self._seen.items()):
            if tour != tour_id:
                continue
            if index not in expected:
                raise LinkError(
                    f"tour report: radio node {index} is not in the node map "
                    f"(radio indices {sorted(expected)})"
                )
            want, node_id = expected[index]
            wrong = sorted(components - {want})
            if wrong:
                raise LinkError(
                    f"tour report: radio node {index} ({node_id!r}) is reported as "
                    f"component {wrong[0]}, but its params went to component {want}"
                )
        for tour, record_nonce, index in sorted(self._conflicts):
            if tour == tour_id and nonce in (None, record_nonce):
                raise LinkError(
                    f"tour report: two different FERRY_TOUR_NODE {index} records "
                    "for one attempt (conflicting duplicate): refused"
                )


def req_mismatches(
    mission: MissionSpec, directory: NodeDirectory
) -> tuple[tuple[str, float, float], ...]:
    """(id, mission req, node's own req) [bit] of each mapped node whose two differ in REAL32.

    REAL32 on both sides: the node's value came as REAL32, and the mission's goes out as one.
    """
    own = {n.node_id: n.req_bits for n in directory.nodes}
    return tuple(
        (spec.id, float(spec.req_bits), float(own[spec.id]))
        for spec in mission.nodes
        if spec.id in own and as_real32(spec.req_bits) != as_real32(own[spec.id])
    )


def req_warning(mismatches: tuple[tuple[str, float, float], ...]) -> str:
    """The one warning line for ``req_mismatches``."""
    parts = "; ".join(f"{i}: mission {m:g} bit, node {n:g} bit" for i, m, n in mismatches)
    return (
        f"the nodes' own data requirements (FERRY_NODE_INFO req_bits) differ from the "
        f"mission's: {parts}; the radio is told the mission's (REQi) and judges the tour "
        "by it"
    )
