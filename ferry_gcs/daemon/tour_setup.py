"""What the GCS pushes for one tour: clamped waypoints, mission items, node and radio params.

Pure (no I/O): ``tour_setup(mission, proposal, tour_id=…, d_max_m=…)`` returns a ``TourSetup``
record that the flight layer sends and the trial log stores.

Wire contract (docs/PROTOCOL.md): node j (mission order = the world's node order, see
docs/DAEMON.md) is component 25 + j with params P_TARGET, RT_DB, SIGMA, PHI; the ferry radio
(component 191) takes TOUR_ID (pushed last), D_MAX_M, D_HARDMAX_M, OPPORTUNISTIC, SERVEk (the node
index the k-th loiter serves) and REQj (node j−1's requirement in bits).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ferry_gcs.config import MissionSpec
from ferry_gcs.learning.trial import PowerParams, Proposal
from ferry_gcs.mavlink.codec import MissionTour, tour_to_items
from ferry_gcs.mavlink.messages import MissionItemInt, wire_fields

__all__ = ["NODE_COMPONENT_BASE", "RT_DB_BOUNDS", "TourSetup", "items_to_dicts", "tour_setup"]

NODE_COMPONENT_BASE = 25
RT_DB_BOUNDS = (-40.0, 40.0)
"""The node's RT_DB range [dB]; a −inf threshold (Reference, Half-power) goes out as −40, where
the sigmoid of eq. (13) is 1 − O(e^−25) for any probe SNR above −15 dB."""
MAX_TOUR_ID = 16_777_215
REFERENCE_TOUR_ID = MAX_TOUR_ID
"""TOUR_ID of the Reference tour flown before trial 0 (trials use their index)."""


@dataclass(frozen=True, slots=True, kw_only=True)
class Clamp:
    """A waypoint the geofence moved."""

    visit: int
    """Position in the tour order."""
    proposed_m: tuple[float, float]
    clamped_m: tuple[float, float]


@dataclass(frozen=True, slots=True, kw_only=True)
class TourSetup:
    """Everything pushed to the vehicle for one tour."""

    tour_id: int
    waypoints_m: tuple[tuple[float, float], ...]
    """Flown waypoints after the geofence clamp, in tour order [m]."""
    clamps: tuple[Clamp, ...]
    items: tuple[MissionItemInt, ...]
    node_params: dict[int, dict[str, float]]
    """Component id → {param: value}."""
    radio_params: dict[str, float]
    """Radio params in push order; TOUR_ID last."""

    def as_dict(self) -> dict[str, Any]:
        """JSON form for trials.jsonl."""
        return {
            "tour_id": self.tour_id,
            "waypoints_m": [list(w) for w in self.waypoints_m],
            "clamps": [{"visit": c.visit, "proposed_m": list(c.proposed_m),
                        "clamped_m": list(c.clamped_m)} for c in self.clamps],
            "items": items_to_dicts(self.items),
            "node_params": {str(k): v for k, v in self.node_params.items()},
            "radio_params": dict(self.radio_params),
        }


def items_to_dicts(items: tuple[MissionItemInt, ...]) -> list[dict[str, Any]]:
    """Mission items as their wire fields."""
    return [wire_fields(it) for it in items]


def _clamp(mission: MissionSpec, waypoints_m: tuple[tuple[float, float], ...]
           ) -> tuple[tuple[tuple[float, float], ...], tuple[Clamp, ...]]:
    if mission.geofence is None:
        return waypoints_m, ()
    pts = np.asarray(waypoints_m, dtype=float).reshape(-1, 2)
    inside = mission.geofence.contains(pts)
    clamped = mission.geofence.clamp(pts)
    out = tuple((float(x), float(y)) for x, y in clamped)
    clamps = tuple(Clamp(visit=k, proposed_m=waypoints_m[k], clamped_m=out[k])
                   for k in range(len(out)) if not inside[k])
    return out, clamps


def node_param_values(power: PowerParams) -> dict[str, float]:
    """A node's P_TARGET/RT_DB/SIGMA/PHI, inside the ranges the node accepts."""
    rt_db = power.rt_db if math.isfinite(power.rt_db) else RT_DB_BOUNDS[0]
    return {
        "P_TARGET": float(np.clip(power.p_target_frac, 0.0, 1.0)),
        "RT_DB": float(np.clip(rt_db, *RT_DB_BOUNDS)),
        "SIGMA": float(np.clip(power.sigma_frac, 0.0, 1.0)),
        "PHI": float(np.clip(power.phi_per_db, 0.01, 100.0)),
    }


def tour_setup(mission: MissionSpec, proposal: Proposal, *, tour_id: int,
               d_max_m: float | None) -> TourSetup:
    """The tour to push for ``proposal``; ``d_max_m`` None = no failsafe range (Reference)."""
    if not 0 <= tour_id <= MAX_TOUR_ID:
        raise ValueError(f"tour_id {tour_id} outside 0..{MAX_TOUR_ID}")
    waypoints_m, clamps = _clamp(mission, proposal.waypoints_m)
    tour = MissionTour(origin=mission.origin, start_m=mission.start_m, waypoints_m=waypoints_m,
                       end_m=mission.end_m, loiter_radius_m=mission.loiter_radius_m,
                       altitude_m=mission.altitude_m, clockwise=mission.loiter_clockwise)
    node_params = {NODE_COMPONENT_BASE + j: node_param_values(p)
                   for j, p in enumerate(proposal.power)}
    radio: dict[str, float] = {
        "D_MAX_M": float(d_max_m) if d_max_m is not None else 0.0,
        "D_HARDMAX_M": float(mission.d_hardmax_m or 0.0),
        "OPPORTUNISTIC": 1.0 if proposal.learning_autopilot else 0.0,
    }
    for k, node in enumerate(mission.tour_order, start=1):
        radio[f"SERVE{k}"] = float(node)
    for j, node_spec in enumerate(mission.nodes, start=1):
        radio[f"REQ{j}"] = float(node_spec.req_bits)
    radio["TOUR_ID"] = float(tour_id)
    return TourSetup(tour_id=tour_id, waypoints_m=waypoints_m, clamps=clamps,
                     items=tour_to_items(tour), node_params=node_params, radio_params=radio)
