"""A scripted ``Vehicle`` for daemon tests (every method of the protocol), flown by
``sitl_sim.core``.

It keeps what the GCS pushed (node params per component, radio params, mission items), decodes
the mission from its degE7 items exactly as the SITL would, and flies it with
``fly_tours`` and ``rng = default_rng([seed, TOUR_ID])`` (the SITL's rule). ``faults`` maps
(tour_id, attempt) to the step that fails on that attempt, to exercise the daemon's retries.
Its ``link`` only has listeners: ``fetch_report`` passes each FERRY_TOUR_NODE record through
them (``on_report_node``), as a real link does, with the ``node_component`` the radio would name
(25 + radio index, or what ``report_components`` scripts per (tour_id, attempt)). It has no
autopilot heartbeats (``on_heartbeat`` registers nothing) and no flight mode (``hold`` is a
no-op).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from ferry_gcs.config import MissionSpec
from ferry_gcs.errors import LinkError, MissionRejected
from ferry_gcs.learning.trial import NodeReport, TourReport
from ferry_gcs.mavlink.codec import items_to_tour
from ferry_gcs.mavlink.flavour import Flavour
from ferry_gcs.mavlink.messages import FerryTourNode, Message, Target, from_target
from ferry_gcs.mavlink.nodes import NodeDirectory, NodeInfo
from ferry_gcs.mavlink.params import as_real32
from ferry_gcs.mavlink.vehicle import TourProgress
from sitl_sim.core.batch import fly_tours
from sitl_sim.core.spec import World
from sitl_sim.core.tour import ServiceMode, TourPlan

NODE_BASE = 25


class LabVehicle:
    def __init__(
        self,
        world: World,
        mission: MissionSpec,
        *,
        seed: int,
        faults: Mapping[tuple[int, int], str] | None = None,
        node_ids: Sequence[str] | None = None,
        speaks_node_info: bool = True,
        report_components: Mapping[tuple[int, int], Sequence[int]] | None = None,
    ) -> None:
        self.world = world
        self.flavour = Flavour.ARDUPILOT
        self.link = ListenerLink()
        self.radio = Target(system=1, component=191)
        self.report_components = dict(report_components or {})
        self.node_ids = (
            tuple(node_ids) if node_ids is not None else tuple(n.id for n in world.nodes)
        )
        """What node component 25 + j answers to discovery (the world's ids unless scripted)."""
        self.speaks_node_info = speaks_node_info
        self.discoveries = 0
        self.mission = mission
        self.seed = seed
        self.faults = dict(faults or {})
        self.node_params: dict[int, dict[str, float]] = {}
        self.radio_params: dict[str, float] = {}
        self.items: tuple[Any, ...] = ()
        self.attempts: dict[int, int] = {}
        self.flown: list[int] = []
        self._report: TourReport | None = None

    def _fault(self, step: str) -> None:
        tour = int(self.radio_params.get("TOUR_ID", -1))
        if self.faults.get((tour, self.attempts.get(tour, 0))) == step:
            if step == "upload":
                raise MissionRejected(1, "MISSION_ACK")
            raise LinkError(f"scripted fault in {step}")

    def wait_vehicle(self, timeout_s: float) -> None:
        return None

    def take_off(self, altitude_m: float, timeout_s: float) -> bool:
        return False  # always airborne, as the lab's aircraft

    def hold(self) -> None:
        return None

    def on_heartbeat(self, callback: Callable[[], None]) -> bool:
        return False

    def on_autopilot(self, callback: Callable[[Message], None]) -> bool:
        return False  # no autopilot link: the flight is not watched (values checks only)

    def drain(self) -> None:
        return None

    def on_report_node(self, callback: Callable[[FerryTourNode], None]) -> bool:
        def listener(msg: Message) -> None:
            if isinstance(msg, FerryTourNode) and from_target(msg, self.radio):
                callback(msg)

        self.link.add_listener(listener)
        return True

    def discover_nodes(self) -> NodeDirectory | None:
        """As the SITL answers FERRY_NODE_INFO: node j of the world is component 25 + j."""
        self.discoveries += 1
        if not self.speaks_node_info:
            return None
        return NodeDirectory(
            nodes=tuple(
                NodeInfo(
                    node_id=i,
                    component=NODE_BASE + j,
                    node_index=j,
                    req_bits=self.world.nodes[j].req_bits,
                )
                for j, i in enumerate(self.node_ids)
            ),
            node_count=len(self.node_ids),
        )

    def push_node_params(self, component: int, values: Mapping[str, float]) -> dict[str, float]:
        echoed = {k: as_real32(v) for k, v in values.items()}
        self.node_params[component] = echoed
        return echoed

    def push_radio_params(self, values: Mapping[str, float]) -> dict[str, float]:
        self.radio_params.update({k: as_real32(v) for k, v in values.items()})
        tour = int(self.radio_params["TOUR_ID"])
        self.attempts[tour] = self.attempts.get(tour, 0) + 1
        return dict(self.radio_params)

    def upload_mission(self, items: Sequence[Any]) -> tuple[Any, ...]:
        self._fault("upload")
        self.items = tuple(items)
        return self.items

    def start_tour(self) -> str:
        self._fault("start")
        return "auto_arm"

    def _plan(self) -> TourPlan:
        tour = items_to_tour(self.items, origin=self.mission.origin)
        n = len(self.world.nodes)
        p = [self.node_params[NODE_BASE + j] for j in range(n)]
        served = [int(self.radio_params[f"SERVE{k + 1}"]) for k in range(len(tour.waypoints_m))]
        d_max = self.radio_params["D_MAX_M"] or math.inf
        hard = self.radio_params["D_HARDMAX_M"] or math.inf
        mode = ServiceMode.LEARNING if self.radio_params["OPPORTUNISTIC"] else ServiceMode.REFERENCE
        return TourPlan(
            waypoints_m=np.array(tour.waypoints_m),
            served_node=np.array(served),
            mode=mode,
            p_target_frac=np.array([q["P_TARGET"] for q in p]),
            rt_db=np.array([q["RT_DB"] for q in p]),
            sigma_frac=np.array([q["SIGMA"] for q in p]),
            phi_per_db=np.array([q["PHI"] for q in p]),
            d_max_m=d_max,
            d_hardmax_m=hard,
        )

    def follow_tour(
        self,
        timeout_s: float,
        on_event: Any = None,
        *,
        tour_id: int | None = None,
        nonce: int | None = None,
    ) -> TourProgress:
        self._fault("follow")
        tour = int(self.radio_params["TOUR_ID"])
        rng = np.random.default_rng([self.seed, tour])
        out = fly_tours([self.world], [self._plan()], [rng]).lane(0)
        self.flown.append(tour)
        self._report = TourReport(
            tour_id=tour,
            length_m=out.length_m,
            duration_s=out.duration_s,
            failsafe=out.failsafe,
            aborted=out.aborted,
            nodes=tuple(
                NodeReport(
                    energy_j=float(out.energy_j[j]),
                    delivered_bits=float(out.delivered_bits[j]),
                    req_bits=self.world.nodes[j].req_bits,
                    eligibility=(float(out.eligibility[j, 0]), float(out.eligibility[j, 1])),
                )
                for j in range(len(self.world.nodes))
            ),
        )
        last = len(self.items) - 1
        return TourProgress(
            reached=tuple(range(1, last + 1)),
            last_seq=last,
            ended_by="item_reached",
            duration_s=out.duration_s,
        )

    def fetch_report(self, tour_id: int, *, nonce: int | None = None) -> TourReport:
        self._fault("report")
        if self._report is None or self._report.tour_id != tour_id:
            raise LinkError(f"no report for tour {tour_id}")
        n = len(self._report.nodes)
        comps = self.report_components.get(
            (tour_id, self.attempts.get(tour_id, 0)), [NODE_BASE + i for i in range(n)]
        )
        for i, (node, comp) in enumerate(zip(self._report.nodes, comps, strict=True)):
            self.link.deliver(
                FerryTourNode(
                    target_system=255,
                    target_component=0,
                    tour_id=tour_id,
                    node_index=i,
                    node_count=n,
                    node_component=comp,
                    energy_j=node.energy_j,
                    delivered_bits=node.delivered_bits,
                    req_bits=node.req_bits,
                    eligibility_p_target=node.eligibility[0],
                    eligibility_rt=node.eligibility[1],
                    src_system=1,
                    src_component=191,
                )
            )
        return self._report


class ListenerLink:
    """The listener half of ``MavLink``: what ``deliver`` gets, every listener sees."""

    def __init__(self) -> None:
        self.listeners: list[Any] = []

    def add_listener(self, listener: Any) -> None:
        self.listeners.append(listener)

    def deliver(self, msg: Any) -> None:
        for listener in self.listeners:
            listener(msg)
