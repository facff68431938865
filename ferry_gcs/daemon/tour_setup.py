"""What the GCS pushes for one tour: clamped waypoints, mission items, node and radio params.

Pure (no I/O): ``tour_setup(mission, proposal, tour_id=…, d_max_m=…)`` returns a ``TourSetup``
record that the flight layer sends and the trial log stores.

Wire contract (docs/PROTOCOL.md): mission node j is the node component ``NodeMap.components[j]``
with params P_TARGET, RT_DB, SIGMA, PHI, and index ``NodeMap.radio_index[j]`` in the radio's node
order. The map comes from node discovery (FERRY_NODE_INFO, matched by id: ``map_nodes``) or, for
a vehicle without it, is positional (component 25 + j, index j). The ferry radio (component 191)
takes TOUR_ID (pushed last), D_MAX_M, D_HARDMAX_M, OPPORTUNISTIC, SERVEk (the radio index of the
node the k-th loiter serves) and REQi (radio node i−1's requirement in bits); its report lists
nodes in radio order, and ``NodeMap.in_mission_order`` turns it into the mission's.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ferry_gcs.config import MissionSpec
from ferry_gcs.errors import NodeMapError
from ferry_gcs.learning.trial import PowerParams, Proposal, TourReport
from ferry_gcs.mavlink.codec import MissionTour, tour_to_items
from ferry_gcs.mavlink.messages import MissionItemInt, wire_fields
from ferry_gcs.mavlink.nodes import NodeDirectory

__all__ = [
    "NODE_COMPONENT_BASE",
    "RT_DB_BOUNDS",
    "NodeMap",
    "TourSetup",
    "items_to_dicts",
    "map_nodes",
    "mission_tour",
    "tour_setup",
]

NODE_COMPONENT_BASE = 25
RT_DB_BOUNDS = (-40.0, 40.0)
"""The node's RT_DB range [dB]; a −inf threshold (Reference, Half-power) goes out as −40, where
the sigmoid of eq. (13) is 1 − O(e^−25) for any probe SNR above −15 dB."""
MAX_TOUR_ID = 16_777_215
REFERENCE_TOUR_ID = MAX_TOUR_ID
"""TOUR_ID of the Reference tour flown before trial 0 (trials use their index)."""


@dataclass(frozen=True, slots=True, kw_only=True)
class NodeMap:
    """Where each mission node is on the vehicle: its component and its radio node index."""

    components: tuple[int, ...]
    """Mission node j -> the MAVLink component that takes its params."""
    radio_index: tuple[int, ...]
    """Mission node j -> its index in the radio's node order (SERVEk, REQi, the report)."""
    by_id: bool
    """True: discovered (FERRY_NODE_INFO); False: the positional fallback."""

    @classmethod
    def positional(cls, n_nodes: int) -> NodeMap:
        """Node j = component 25 + j = radio index j (a vehicle without FERRY_NODE_INFO)."""
        return cls(
            components=tuple(NODE_COMPONENT_BASE + j for j in range(n_nodes)),
            radio_index=tuple(range(n_nodes)),
            by_id=False,
        )

    def in_mission_order(self, report: TourReport) -> TourReport:
        """The radio's report (nodes in radio order) with its nodes in mission order."""
        if len(report.nodes) != len(self.radio_index):
            raise ValueError(
                f"the report has {len(report.nodes)} nodes, the mission {len(self.radio_index)}"
            )
        return dataclasses.replace(report, nodes=tuple(report.nodes[i] for i in self.radio_index))

    def as_dict(self, node_ids: tuple[str, ...]) -> dict[str, Any]:
        """JSON form for trials.jsonl (``setup.nodes``)."""
        return {
            "by_id": self.by_id,
            "nodes": [
                {"id": i, "component": c, "radio_index": r}
                for i, c, r in zip(node_ids, self.components, self.radio_index, strict=True)
            ],
        }


def map_nodes(mission: MissionSpec, directory: NodeDirectory, *, where: str) -> NodeMap:
    """Mission nodes to the discovered node components, by id, one to one.

    Raises ``NodeMapError`` (one line, ``where: nodes[i].id: ...``) for a duplicate id on the
    vehicle, a mission node no component reports, or a vehicle node the mission does not list.
    """
    by_id: dict[str, int] = {}
    for k, node in enumerate(directory.nodes):
        if node.node_id in by_id:
            first = directory.nodes[by_id[node.node_id]]
            raise NodeMapError(
                f"{where}: nodes: node id {node.node_id!r} is reported by two "
                f"node components ({first.component} and {node.component})"
            )
        by_id[node.node_id] = k
    vehicle = ", ".join(f"{n.node_id} (component {n.component})" for n in directory.nodes)
    silent = directory.silent_indices()
    for i, node_spec in enumerate(mission.nodes):
        if node_spec.id not in by_id:
            note = (
                f"; radio node indices {', '.join(map(str, silent))} did not answer"
                if silent
                else ""
            )
            raise NodeMapError(
                f"{where}: nodes[{i}].id: {node_spec.id!r} has no node component "
                f"on the vehicle (the vehicle's nodes: {vehicle or 'none'}{note})"
            )
    listed = set(mission.node_ids)
    for node in directory.nodes:
        if node.node_id not in listed:
            raise NodeMapError(
                f"{where}: nodes: the vehicle's node {node.node_id!r} (component "
                f"{node.component}) is not in the mission; list every node "
                "the ferry radio serves"
            )
    found = [directory.nodes[by_id[i]] for i in mission.node_ids]
    return NodeMap(
        components=tuple(n.component for n in found),
        radio_index=tuple(n.node_index for n in found),
        by_id=True,
    )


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
    nodes: NodeMap
    """The mission-node map the params were addressed by (and the report is read through)."""
    node_ids: tuple[str, ...] = ()
    """The mission's node ids, in mission order (for the record)."""

    def as_dict(self) -> dict[str, Any]:
        """JSON form for trials.jsonl."""
        return {
            "tour_id": self.tour_id,
            "waypoints_m": [list(w) for w in self.waypoints_m],
            "clamps": [
                {"visit": c.visit, "proposed_m": list(c.proposed_m), "clamped_m": list(c.clamped_m)}
                for c in self.clamps
            ],
            "items": items_to_dicts(self.items),
            "node_params": {str(k): v for k, v in self.node_params.items()},
            "radio_params": dict(self.radio_params),
            "nodes": self.nodes.as_dict(self.node_ids),
        }


def items_to_dicts(items: tuple[MissionItemInt, ...]) -> list[dict[str, Any]]:
    """Mission items as their wire fields."""
    return [wire_fields(it) for it in items]


def _clamp(
    mission: MissionSpec, waypoints_m: tuple[tuple[float, float], ...]
) -> tuple[tuple[tuple[float, float], ...], tuple[Clamp, ...]]:
    if mission.geofence is None:
        return waypoints_m, ()
    pts = np.asarray(waypoints_m, dtype=float).reshape(-1, 2)
    inside = mission.geofence.contains(pts)
    clamped = mission.geofence.clamp(pts)
    out = tuple((float(x), float(y)) for x, y in clamped)
    clamps = tuple(
        Clamp(visit=k, proposed_m=waypoints_m[k], clamped_m=out[k])
        for k in range(len(out))
        if not inside[k]
    )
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


def mission_tour(mission: MissionSpec, waypoints_m: tuple[tuple[float, float], ...]) -> MissionTour:
    """The tour mission through ``waypoints_m``: the mission's a, c, altitude, loiter radius and
    direction, and its acceptance radius in the NAV_WAYPOINTs (param2)."""
    return MissionTour(
        origin=mission.origin,
        start_m=mission.start_m,
        waypoints_m=waypoints_m,
        end_m=mission.end_m,
        loiter_radius_m=mission.loiter_radius_m,
        altitude_m=mission.altitude_m,
        clockwise=mission.loiter_clockwise,
        acceptance_radius_m=mission.acceptance_radius_m,
    )


def tour_setup(
    mission: MissionSpec,
    proposal: Proposal,
    *,
    tour_id: int,
    d_max_m: float | None,
    nodes: NodeMap | None = None,
) -> TourSetup:
    """The tour to push for ``proposal``; ``d_max_m`` None = no failsafe range (Reference).

    ``nodes`` None = the positional map (mission node j = component 25 + j = radio index j).
    """
    if not 0 <= tour_id <= MAX_TOUR_ID:
        raise ValueError(f"tour_id {tour_id} outside 0..{MAX_TOUR_ID}")
    nodes = nodes or NodeMap.positional(len(mission.nodes))
    if len(nodes.components) != len(mission.nodes):
        raise ValueError(
            f"node map of {len(nodes.components)} nodes for a mission of {len(mission.nodes)}"
        )
    waypoints_m, clamps = _clamp(mission, proposal.waypoints_m)
    tour = mission_tour(mission, waypoints_m)
    node_params = {nodes.components[j]: node_param_values(p) for j, p in enumerate(proposal.power)}
    radio: dict[str, float] = {
        "D_MAX_M": float(d_max_m) if d_max_m is not None else 0.0,
        "D_HARDMAX_M": float(mission.d_hardmax_m or 0.0),
        "OPPORTUNISTIC": 1.0 if proposal.learning_autopilot else 0.0,
    }
    for k, node in enumerate(mission.tour_order, start=1):
        radio[f"SERVE{k}"] = float(nodes.radio_index[node])
    # REQi in radio order (REQ1 first), each the requirement of the mission node mapped there.
    for j in sorted(range(len(mission.nodes)), key=lambda j: nodes.radio_index[j]):
        radio[f"REQ{nodes.radio_index[j] + 1}"] = float(mission.nodes[j].req_bits)
    radio["TOUR_ID"] = float(tour_id)
    return TourSetup(
        tour_id=tour_id,
        waypoints_m=waypoints_m,
        clamps=clamps,
        items=tour_to_items(tour),
        node_params=node_params,
        radio_params=radio,
        nodes=nodes,
        node_ids=mission.node_ids,
    )
