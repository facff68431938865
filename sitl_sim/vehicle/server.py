"""``ferry-sitl serve``'s vehicle: autopilot + ferry radio + nodes on one link, and its run loop.

Routing: a message whose ``target_system`` is 0 or 1 goes to every component whose id equals its
``target_component`` (0 = all). Speed: ``speedup`` × real time, or ``None`` = lock-step as fast
as possible while a mission is being flown (real time otherwise, so an idle SITL costs no CPU).
The flight is a pure function of the mission, the params, ``seed`` and TOUR_ID: wall time only
paces it.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable

from sitl_sim.core.spec import World
from sitl_sim.vehicle.autopilot import Autopilot, Boot
from sitl_sim.vehicle.geo import Origin
from sitl_sim.vehicle.link import Link
from sitl_sim.vehicle.mission_items import MissionItem
from sitl_sim.vehicle.navigator import Pose
from sitl_sim.vehicle.outgoing import Outgoing
from sitl_sim.vehicle.params import ParamSpec, ParamTable, text_field
from sitl_sim.vehicle.personality import ARDUPLANE, Personality
from sitl_sim.vehicle.radio import RADIO_COMPONENT, FerryRadio, node_component
from sitl_sim.vehicle.telemetry import Streams, boot_ms_of
from sitl_sim.vehicle.tourflight import CoreTour, is_tour_mission, tour_inputs

__all__ = ["Vehicle", "run"]

log = logging.getLogger(__name__)

_MAX_BURST_S = 0.005
"""Lock-step mode: fly at most this long [s wall] before serving the link again."""
FIELD_STEP = "FIELD_STEP"
"""NAMED_VALUE_INT name of a field companion's step acknowledgement (lock-step, docs/SITL.md)."""
FIELD_LOCK = "FIELD_LOCK"
"""NAMED_VALUE_INT name of our answer to a field companion's HEARTBEAT (``--no-field``): "send
me FIELD_STEPs". A real autopilot never sends it, so the field never floods one with them."""
_PEER_TIMEOUT_S = 3.0
"""A field companion silent (no HEARTBEAT) this long [s wall] no longer holds the lock-step."""
_ACK_TIMEOUT_S = 1.0
"""Lock-step: step on anyway after waiting this long [s wall] for a FIELD_STEP."""


class Vehicle:
    """Every component of the simulated system 1, sans-I/O: messages in, ``Outgoing`` out.

    Parameters
    ----------
    world : World
        The truth.
    origin : Origin
        Home and the ENU frame.
    seed : int
        The SITL seed; tour draws come from ``default_rng([seed, TOUR_ID])``.
    field_on : bool
        Simulate the ferry radio and nodes (``False`` = ``serve --no-field``).
    clock : callable () -> float
        Wall clock [s] for protocol timeouts and stream rates.
    personality : Personality
        The autopilot's face on the wire: ArduPlane (default) or PX4 (``serve --autopilot``).
    boot : Boot, optional
        ArduPlane's boot behaviours (pre-arm delay, refused COUNT, on the ground); off.
    """

    def __init__(
        self,
        world: World,
        origin: Origin,
        *,
        seed: int,
        field_on: bool = True,
        clock: Callable[[], float] = time.monotonic,
        personality: Personality = ARDUPLANE,
        boot: Boot | None = None,
    ) -> None:
        self.world = world
        self.origin = origin
        self.seed = seed
        self.radio = FerryRadio(world, clock=clock) if field_on else None
        factory = self._tour_factory if field_on else None
        self.autopilot = Autopilot(
            world.aircraft,
            origin,
            start_m=world.start_m,
            clock=clock,
            tour_factory=factory,
            personality=personality,
            boot=boot,
        )
        self.ap_params = ParamTable(
            [
                ParamSpec(name="SYSID_THISMAV", default=1.0, read_only=True),
                ParamSpec(
                    name="WP_LOITER_RAD", default=world.aircraft.turn_radius_m, read_only=True
                ),
            ],
            component=1,
        )
        extra = (
            []
            if self.radio is None
            else [RADIO_COMPONENT] + [node_component(j) for j in range(len(world.nodes))]
        )
        self.components = [1, *extra]
        self.streams = Streams(self.autopilot, components=extra, t0_s=clock())
        self._clock = clock
        self.last_tour: CoreTour | None = None
        self.autopilot.pose_each_step = not field_on
        self._peer_heard_s = -math.inf
        self._awaiting: tuple[int, float] | None = None
        """Lock-step: (time_boot_ms of the last step, wall time it was sent) until its ack."""
        self._lock_offer_due = False

    def _tour_factory(self, items: tuple[MissionItem, ...], pose: Pose) -> CoreTour | None:
        radio = self.radio
        if radio is None or not is_tour_mission(items) or len(items) - 3 > radio.n_nodes:
            return None
        world, plan = tour_inputs(self.world, self.origin, items, radio)
        self.last_tour = CoreTour(
            world,
            plan,
            seed=self.seed,
            tour_id=radio.tour_id(),
            radio=radio,
            last_seq=len(items) - 1,
        )
        return self.last_tour

    def on_message(self, msg: object) -> list[Outgoing]:
        """Route one incoming message to the components it addresses."""
        if self.radio is None and self._from_field(msg):
            return self._lock_offer()
        target = getattr(msg, "target_system", None)
        if target not in (0, 1):
            return []
        comp = int(getattr(msg, "target_component", 0))
        src = (msg.get_srcSystem(), msg.get_srcComponent())  # type: ignore[attr-defined]
        kind = msg.get_type()  # type: ignore[attr-defined]
        out: list[Outgoing] = []
        if comp in (0, 1):
            out += (
                self.ap_params.on_message(msg)
                if kind.startswith("PARAM_")
                else self.autopilot.on_message(msg, src)
            )
        if self.radio is not None:
            if comp in (0, RADIO_COMPONENT):
                out += self.radio.on_message(msg)
            out += self.radio.on_node_message(comp, msg)
        return out

    def _from_field(self, msg: object) -> bool:
        """A field companion's HEARTBEAT or step ack (``--no-field`` only); True = consumed."""
        src = (msg.get_srcSystem(), msg.get_srcComponent())  # type: ignore[attr-defined]
        if src != (1, RADIO_COMPONENT):
            return False
        kind = msg.get_type()  # type: ignore[attr-defined]
        if kind == "HEARTBEAT":
            self._peer_heard_s = self._clock()
            self._lock_offer_due = True
            return True
        # Only NAMED_VALUE_INT has a `name` field; pymavlink logs an error when `.name` is read
        # on other messages (it means the message's name there), so look at the type first.
        if kind == "NAMED_VALUE_INT" and text_field(msg.name) == FIELD_STEP:  # type: ignore[attr-defined]
            acked_ms = int(msg.value)  # type: ignore[attr-defined]
            if self._awaiting is not None and acked_ms == self._awaiting[0]:
                self._awaiting = None
            return True
        return False

    def _lock_offer(self) -> list[Outgoing]:
        if not self._lock_offer_due:
            return []
        self._lock_offer_due = False
        return [
            Outgoing(
                name="named_value_int",
                component=1,
                fields={
                    "time_boot_ms": boot_ms_of(self.autopilot.time_s),
                    "name": FIELD_LOCK.encode(),
                    "value": 1,
                },
            )
        ]

    @property
    def field_peer(self) -> bool:
        """A field companion is heard (its HEARTBEAT within ``_PEER_TIMEOUT_S``)."""
        return self.radio is None and self._clock() - self._peer_heard_s < _PEER_TIMEOUT_S

    @property
    def waiting_for_field(self) -> bool:
        """Lock-step: the last step is not yet acknowledged (and the wait has not timed out)."""
        if self._awaiting is None:
            return False
        if self._clock() - self._awaiting[1] > _ACK_TIMEOUT_S or not self.field_peer:
            log.warning(
                "field companion did not acknowledge step %d; stepping on", self._awaiting[0]
            )
            self._awaiting = None
        return self._awaiting is not None

    def lock_step(self) -> list[Outgoing]:
        """One Δt, then hold the next one until the field companion acknowledges this one."""
        out = self.step()
        if not self.autopilot.pose_each_step:  # a field companion already gets every pose
            out += self.streams.due_sim()
        if self.field_peer:
            self._awaiting = (boot_ms_of(self.autopilot.time_s), self._clock())
        return out

    def poll(self) -> list[Outgoing]:
        """Timeouts, report re-sends and due streams."""
        out = self.autopilot.poll()
        if self.radio is not None:
            out += self.radio.poll()
        return out + self.streams.due(self._clock())

    def step(self) -> list[Outgoing]:
        """One simulated Δt."""
        return self.autopilot.step()

    @property
    def mission_active(self) -> bool:
        """A mission is being flown (lock-step mode runs flat out only then)."""
        ap = self.autopilot
        return ap.armed and (ap.touring or ap.mission_state == 3)


def run(
    vehicle: Vehicle,
    link: Link,
    *,
    speedup: float | None,
    stop: Callable[[], bool],
    clock: Callable[[], float] = time.monotonic,
) -> None:
    """Serve ``link`` until ``stop()``: read, answer, fly, stream."""
    dt_s = vehicle.world.aircraft.dt_s
    last_s = clock()
    budget_s = 0.0
    while not stop():
        for msg in link.receive():
            link.send_all(vehicle.on_message(msg))
        link.send_all(vehicle.poll())
        now_s = clock()
        lock_step = speedup is None and vehicle.mission_active
        if lock_step:
            while (
                vehicle.mission_active
                and not vehicle.waiting_for_field
                and clock() - now_s < _MAX_BURST_S
            ):
                link.send_all(vehicle.lock_step())
            if vehicle.waiting_for_field:
                link.wait(0.002)
            budget_s, last_s = 0.0, clock()
            continue
        armed = vehicle.autopilot.armed
        budget_s = budget_s + (now_s - last_s) * (speedup or 1.0) if armed else 0.0
        last_s = now_s
        while budget_s >= dt_s:
            budget_s -= dt_s
            link.send_all(vehicle.step())
        link.wait(min(0.01, max(0.0, (dt_s - budget_s) / (speedup or 1.0))))
