"""The ferry radio (component 191) and the sensor-node components (25 + j), sans-I/O.

Parameters follow the wire contract: nodes hold their power policy (P_TARGET, RT_DB, SIGMA, PHI);
the radio holds TOUR_ID, D_MAX_M, D_HARDMAX_M, OPPORTUNISTIC, NODE_COUNT (read-only), SERVEk (node
served by the k-th NAV_LOITER_UNLIM), REQj (node j−1's requirement [bit]) and NONCE_HI/NONCE_LO
(the GCS's 48-bit nonce for the attempt, echoed in every record of the tour's report). The tour
report is delivered reliably: FERRY_TOUR_SUMMARY + one FERRY_TOUR_NODE per node at the end of a
tour, again every ``resend_s`` and on FERRY_TOUR_REPORT_REQUEST, until
FERRY_TOUR_REPORT_ACK(tour_id).

Each node component also says who it is: MAV_CMD_REQUEST_MESSAGE(FERRY_NODE_INFO), addressed to
it or broadcast, is answered with COMMAND_ACK and FERRY_NODE_INFO (the world's node id, its
index, the node count), so a GCS maps its mission's nodes to components by id, not by position.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

from sitl_sim.core.field import FieldState
from sitl_sim.core.spec import World
from sitl_sim.vehicle.outgoing import Outgoing
from sitl_sim.vehicle.params import ParamSpec, ParamTable

__all__ = [
    "FERRY_NODE_INFO_ID",
    "FLAG_ABORTED",
    "FLAG_COMPLETE",
    "FLAG_FAILSAFE",
    "NODE_COMPONENT_BASE",
    "RADIO_COMPONENT",
    "FerryRadio",
    "RadioNodeReport",
    "RadioTourReport",
    "SensorNode",
    "node_component",
    "node_params",
    "node_reports",
]

RADIO_COMPONENT = 191
NODE_COMPONENT_BASE = 25
FLAG_FAILSAFE, FLAG_ABORTED, FLAG_COMPLETE = 1, 2, 4
FERRY_NODE_INFO_ID = 53404
"""Message id of FERRY_NODE_INFO (ferry_dialect/ferry.xml)."""
_REQUEST_MESSAGE = 512
_ACCEPTED, _UNSUPPORTED = 0, 3
_MAX_TOUR_ID = 16777215.0
"""Largest integer a REAL32 holds exactly (2^24 − 1)."""


def node_component(index: int) -> int:
    """MAVLink component id of node ``index`` (0-based, world order)."""
    return NODE_COMPONENT_BASE + index


def node_params(index: int) -> ParamTable:
    """One node's power-policy parameters, initialised to docs/MODEL.md's θ_p = [1.0, −30 dB]."""
    return ParamTable(
        [
            ParamSpec(name="P_TARGET", default=1.0, lo=0.0, hi=1.0),
            ParamSpec(name="RT_DB", default=-30.0, lo=-40.0, hi=40.0),
            ParamSpec(name="SIGMA", default=0.2, lo=0.0, hi=1.0),
            ParamSpec(name="PHI", default=1.0, lo=0.01, hi=100.0),
        ],
        component=node_component(index),
    )


class SensorNode:
    """One node component: its power-policy params and its identity (FERRY_NODE_INFO)."""

    def __init__(self, *, node_id: str, index: int, count: int, req_bits: float) -> None:
        self.params = node_params(index)
        self.component = node_component(index)
        self.node_id = node_id
        self.index = index
        self.count = count
        self.req_bits = req_bits

    def on_message(self, msg: object) -> list[Outgoing]:
        """PARAM_* and COMMAND_LONG addressed to this node (or broadcast to component 0)."""
        kind = msg.get_type()  # type: ignore[attr-defined]
        if kind.startswith("PARAM_"):
            return self.params.on_message(msg)
        if kind != "COMMAND_LONG":
            return []
        command = int(msg.command)  # type: ignore[attr-defined]
        asked = int(msg.param1)  # type: ignore[attr-defined]
        wanted = command == _REQUEST_MESSAGE and asked == FERRY_NODE_INFO_ID
        if not wanted and int(msg.target_component) == 0:  # type: ignore[attr-defined]
            # A broadcast command meant for another component: n UNSUPPORTED ACKs would only
            # be noise to the GCS transaction waiting for the autopilot's.
            return []
        src = (msg.get_srcSystem(), msg.get_srcComponent())  # type: ignore[attr-defined]
        ack = Outgoing(
            name="command_ack",
            component=self.component,
            fields={
                "command": command,
                "result": _ACCEPTED if wanted else _UNSUPPORTED,
                "target_system": src[0],
                "target_component": src[1],
            },
        )
        return [ack, self.info(src)] if wanted else [ack]

    def info(self, to: tuple[int, int] = (0, 0)) -> Outgoing:
        """FERRY_NODE_INFO addressed to ``to`` (system, component)."""
        return Outgoing(
            name="ferry_node_info",
            component=self.component,
            fields={
                "target_system": to[0],
                "target_component": to[1],
                "node_id": self.node_id.encode("ascii")[:16],
                "node_index": self.index,
                "node_count": self.count,
                "req_bits": self.req_bits,
            },
        )


@dataclass(frozen=True, slots=True, kw_only=True)
class RadioNodeReport:
    """One node's part of the radio's tour report, as FERRY_TOUR_NODE sends it.

    The SITL side's record; the GCS turns the wire message into its own
    ``ferry_gcs.learning.trial.NodeReport`` (one eligibility pair, mission order).
    """

    energy_j: float
    delivered_bits: float
    req_bits: float
    eligibility_p_target: float
    eligibility_rt: float


def node_reports(field: FieldState) -> tuple[RadioNodeReport, ...]:
    """Each node's part of a report, from lane 0 of a core field state (serve and field modes)."""
    req = field.lanes.req_bits[0]
    return tuple(
        RadioNodeReport(
            energy_j=float(field.energy_j[0, j]),
            delivered_bits=float(req[j] - max(field.remaining_bits[0, j], 0.0)),
            req_bits=float(req[j]),
            eligibility_p_target=float(field.elig_p_target[0, j]),
            eligibility_rt=float(field.elig_rt[0, j]),
        )
        for j in range(req.shape[0])
    )


@dataclass(frozen=True, slots=True, kw_only=True)
class RadioTourReport:
    """What the radio reports about one finished tour (FERRY_TOUR_SUMMARY's fields + its nodes).

    The SITL side's record (raw flags, d_max as applied, radio node order); the GCS reads it off
    the wire as ``ferry_gcs.learning.trial.TourReport``.
    """

    tour_id: int
    length_m: float
    duration_s: float
    d_max_m: float
    """Failsafe range applied [m]; inf when none (sent as −1)."""
    flags: int
    nodes: tuple[RadioNodeReport, ...]


def _radio_specs(world: World) -> list[ParamSpec]:
    n = len(world.nodes)
    specs = [
        ParamSpec(name="TOUR_ID", default=0.0, lo=0.0, hi=_MAX_TOUR_ID, integer=True),
        ParamSpec(name="D_MAX_M", default=0.0, lo=1e-9, allow_zero=True),
        ParamSpec(name="D_HARDMAX_M", default=0.0, lo=1e-9, allow_zero=True),
        ParamSpec(name="OPPORTUNISTIC", default=1.0, lo=0.0, hi=1.0, integer=True),
        ParamSpec(name="NODE_COUNT", default=float(n), read_only=True),
        ParamSpec(name="NONCE_HI", default=0.0, lo=0.0, hi=_MAX_TOUR_ID, integer=True),
        ParamSpec(name="NONCE_LO", default=0.0, lo=0.0, hi=_MAX_TOUR_ID, integer=True),
    ]
    specs += [
        ParamSpec(name=f"SERVE{k + 1}", default=float(k), lo=0.0, hi=float(n - 1), integer=True)
        for k in range(n)
    ]
    specs += [
        ParamSpec(name=f"REQ{j + 1}", default=node.req_bits, lo=1e-9)
        for j, node in enumerate(world.nodes)
    ]
    return specs


class FerryRadio:
    """Radio parameters and the reliable tour-report exchange.

    Parameters
    ----------
    world : World
        Gives the node count and the default data requirements.
    clock : callable () -> float
        Monotonic wall time [s] for the 1 s report re-sends.
    """

    def __init__(self, world: World, *, clock: Callable[[], float], resend_s: float = 1.0) -> None:
        self.params = ParamTable(
            _radio_specs(world), component=RADIO_COMPONENT, on_set=self._on_param_set
        )
        n = len(world.nodes)
        self.sensors = [
            SensorNode(node_id=node.id, index=j, count=n, req_bits=node.req_bits)
            for j, node in enumerate(world.nodes)
        ]
        self.nodes = [s.params for s in self.sensors]
        """Each node's param table, in world order."""
        self._clock = clock
        self._resend_s = resend_s
        self._reports: dict[int, RadioTourReport] = {}
        self._nonces: dict[int, int] = {}
        """tour_id -> the nonce (NONCE_HI·2^24 + NONCE_LO) its report echoes."""
        self._unacked: dict[int, float] = {}
        """tour_id -> wall time of the last send."""

    @property
    def n_nodes(self) -> int:
        """Number of sensor nodes."""
        return len(self.nodes)

    def on_node_message(self, component: int, msg: object) -> list[Outgoing]:
        """Route a message addressed to ``component`` (0 = all) to the node components."""
        out: list[Outgoing] = []
        for node in self.sensors:
            if component in (0, node.component):
                out += node.on_message(msg)
        return out

    def serve_order(self, n_loiters: int) -> list[int]:
        """Node index served by each NAV_LOITER_UNLIM in mission order (SERVEk)."""
        return [int(self.params[f"SERVE{k + 1}"]) for k in range(min(n_loiters, self.n_nodes))]

    def req_bits(self) -> list[float]:
        """Data requirement of each node [bit] (REQj)."""
        return [self.params[f"REQ{j + 1}"] for j in range(self.n_nodes)]

    def tour_id(self) -> int:
        """The id the next tour will carry."""
        return int(self.params["TOUR_ID"])

    def nonce(self) -> int:
        """The GCS's nonce for the next tour: NONCE_HI·2^24 + NONCE_LO (48 bits; 0 = none)."""
        return int(self.params["NONCE_HI"]) << 24 | int(self.params["NONCE_LO"])

    def limit_m(self, name: str) -> float:
        """D_MAX_M or D_HARDMAX_M as a range [m]; 0 on the wire means none (inf)."""
        value = self.params[name]
        return math.inf if value == 0.0 else value

    def _on_param_set(self, name: str, value: float) -> None:
        if name == "TOUR_ID":
            # A tour with this id is about to fly (again): a report kept from an earlier flight
            # under the same id (a retry, a GCS that was killed and resumed) is stale. It is
            # neither re-sent nor served any more, so the GCS can only get the new flight's.
            self._reports.pop(int(value), None)
            self._unacked.pop(int(value), None)

    # ---------------------------------------------------------------- reports
    def finish(self, report: RadioTourReport) -> list[Outgoing]:
        """A tour ended: keep its report, send it now and until it is acknowledged."""
        self._reports[report.tour_id] = report
        # The report echoes the nonce the GCS set for this attempt (a retry of the tour gets a
        # fresh one, so the earlier attempt's report cannot pass for this one's).
        self._nonces[report.tour_id] = self.nonce()
        self._unacked[report.tour_id] = self._clock()
        return self._report_msgs(report.tour_id)

    def poll(self) -> list[Outgoing]:
        """Re-send every unacknowledged report whose last send is ``resend_s`` old."""
        now_s = self._clock()
        out: list[Outgoing] = []
        for tour_id, sent_s in list(self._unacked.items()):
            if now_s - sent_s >= self._resend_s:
                self._unacked[tour_id] = now_s
                out += self._report_msgs(tour_id)
        return out

    def on_message(self, msg: object) -> list[Outgoing]:
        """Params, FERRY_TOUR_REPORT_REQUEST and FERRY_TOUR_REPORT_ACK addressed to the radio."""
        kind = msg.get_type()  # type: ignore[attr-defined]
        if kind == "FERRY_TOUR_REPORT_REQUEST":
            return self._report_msgs(int(msg.tour_id))  # type: ignore[attr-defined]
        if kind == "FERRY_TOUR_REPORT_ACK":
            self._unacked.pop(int(msg.tour_id), None)  # type: ignore[attr-defined]
            return []
        return self.params.on_message(msg)

    def pending(self) -> list[int]:
        """Tour ids whose report is not yet acknowledged."""
        return sorted(self._unacked)

    def _report_msgs(self, tour_id: int) -> list[Outgoing]:
        report = self._reports.get(tour_id)
        if report is None:
            return [_summary(tour_id, 0.0, 0.0, -1.0, 0, 0)]
        d_max = -1.0 if math.isinf(report.d_max_m) else report.d_max_m
        nonce = self._nonces.get(tour_id, 0)
        out = [
            _summary(
                tour_id,
                report.length_m,
                report.duration_s,
                d_max,
                report.flags,
                len(report.nodes),
                nonce,
            )
        ]
        for j, node in enumerate(report.nodes):
            out.append(
                Outgoing(
                    name="ferry_tour_node",
                    component=RADIO_COMPONENT,
                    fields={
                        "target_system": 0,
                        "target_component": 0,
                        "tour_id": tour_id,
                        "node_index": j,
                        "node_count": len(report.nodes),
                        "node_component": node_component(j),
                        "energy_j": node.energy_j,
                        "delivered_bits": node.delivered_bits,
                        "req_bits": node.req_bits,
                        "eligibility_p_target": node.eligibility_p_target,
                        "eligibility_rt": node.eligibility_rt,
                        "nonce": nonce,
                    },
                )
            )
        return out


def _summary(
    tour_id: int,
    length_m: float,
    duration_s: float,
    d_max_m: float,
    flags: int,
    count: int,
    nonce: int = 0,
) -> Outgoing:
    return Outgoing(
        name="ferry_tour_summary",
        component=RADIO_COMPONENT,
        fields={
            "target_system": 0,
            "target_component": 0,
            "tour_id": tour_id,
            "length_m": length_m,
            "duration_s": duration_s,
            "d_max_m": d_max_m,
            "flags": flags,
            "node_count": count,
            "nonce": nonce,
        },
    )
