"""JSON forms of what a trial exchanges (``Proposal``, ``TourReport``), both ways, exactly.

Python's ``json`` writes a float with ``repr`` and reads it back bit for bit, and writes
``-Infinity`` for Half-power's R_T = −inf, so a logged record re-enters the learner unchanged.
"""

from __future__ import annotations

from typing import Any

from ferry_gcs.learning.trial import NodeReport, PowerParams, Proposal, TourReport

__all__ = ["proposal_from_dict", "proposal_to_dict", "report_from_dict", "report_to_dict",
           "total_energy_j"]


def proposal_to_dict(p: Proposal) -> dict[str, Any]:
    """A ``Proposal`` as plain JSON types."""
    return {
        "waypoints_m": [[float(x), float(y)] for x, y in p.waypoints_m],
        "power": [
            {"p_target_frac": float(q.p_target_frac), "rt_db": float(q.rt_db),
             "sigma_frac": float(q.sigma_frac), "phi_per_db": float(q.phi_per_db)}
            for q in p.power
        ],
        "learning_autopilot": bool(p.learning_autopilot),
    }


def proposal_from_dict(d: dict[str, Any]) -> Proposal:
    """Inverse of ``proposal_to_dict``."""
    return Proposal(
        waypoints_m=tuple((float(x), float(y)) for x, y in d["waypoints_m"]),
        power=tuple(PowerParams(**q) for q in d["power"]),
        learning_autopilot=bool(d["learning_autopilot"]),
    )


def report_to_dict(r: TourReport) -> dict[str, Any]:
    """A ``TourReport`` as plain JSON types (nodes in mission order)."""
    return {
        "tour_id": int(r.tour_id),
        "length_m": float(r.length_m),
        "duration_s": float(r.duration_s),
        "failsafe": bool(r.failsafe),
        "aborted": bool(r.aborted),
        "nodes": [
            {"energy_j": float(n.energy_j), "delivered_bits": float(n.delivered_bits),
             "req_bits": float(n.req_bits), "eligibility": [float(e) for e in n.eligibility]}
            for n in r.nodes
        ],
    }


def report_from_dict(d: dict[str, Any]) -> TourReport:
    """Inverse of ``report_to_dict``."""
    return TourReport(
        tour_id=int(d["tour_id"]),
        length_m=float(d["length_m"]),
        duration_s=float(d["duration_s"]),
        failsafe=bool(d["failsafe"]),
        aborted=bool(d["aborted"]),
        nodes=tuple(
            NodeReport(energy_j=float(n["energy_j"]), delivered_bits=float(n["delivered_bits"]),
                       req_bits=float(n["req_bits"]),
                       eligibility=(float(n["eligibility"][0]), float(n["eligibility"][1])))
            for n in d["nodes"]
        ),
    )


def total_energy_j(report: TourReport) -> float:
    """Σ_j E_j of a tour [J] (unweighted; the reward applies φ_j)."""
    return float(sum(n.energy_j for n in report.nodes))
