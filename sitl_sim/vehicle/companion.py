"""``ferry-sitl field``: the ferry radio and the nodes ALONE, following an external autopilot.

A companion on system 1 (component 191, HEARTBEAT ONBOARD_CONTROLLER / INVALID: never a
vehicle) with two faces, sans-I/O:

- toward the autopilot (1/1): it asks for GLOBAL_POSITION_INT and ATTITUDE at 10 Hz
  (SET_MESSAGE_INTERVAL, re-asked each second until ACCEPTED), reads HEARTBEAT,
  MISSION_CURRENT, MISSION_ITEM_REACHED, ATTITUDE and GLOBAL_POSITION_INT, downloads the
  mission (at connect, when MISSION_CURRENT's total changes and at every tour start), and
  releases a NAV_LOITER_UNLIM with DO_SET_MISSION_CURRENT(seq + 1) (COMMAND_LONG 224, ACK
  checked, re-sent, STATUSTEXT on failure). Paired with ``serve --no-field``, which announces
  itself with NAMED_VALUE_INT "FIELD_LOCK" (in answer to our HEARTBEAT), after each
  GLOBAL_POSITION_INT it has used it sends NAMED_VALUE_INT "FIELD_STEP" (value = that
  time_boot_ms): ``--speedup max`` waits for it before its next step (the lock-step,
  docs/SITL.md). A real autopilot never announces it, so
  it never gets one: ArduPilot forwards such broadcasts to every port (the GCS's radio too).
- toward the GCS: the radio (191) and node (25 + j) components, their params and the tour report,
  exactly as ``serve`` presents them.

Tour lifecycle: MISSION_CURRENT goes to 1 (started in AUTO) -> the next change away from 1 means
the aircraft left a: the field tour starts, t0 = the last pose sample (the aircraft at a) ->
MISSION_ITEM_REACHED of the last item: the next pose sample is the tour's last step, then the
report. ArduPlane switches itself to RTL at the mission's end, and that HEARTBEAT can come before
the last pose of the leg or before MISSION_ITEM_REACHED: leaving AUTO with the last item c
current (or reached) ends the tour as completed. A restart at 1, disarm or leaving AUTO before c
aborts it (flag ABORTED).

Autopilot flavour, from HEARTBEAT.autopilot (ArduPlane until the first HEARTBEAT says 12):
ArduPlane (AUTO = custom mode 10, home at seq 0, tour items from seq 1) or PX4 (AUTO.MISSION =
main 4 / sub 4, no home item: the tour from seq 0, every wire seq one lower). Inside, seqs are
ArduPlane's: a PX4 download gets a placeholder home prepended, incoming seqs (MISSION_CURRENT,
MISSION_ITEM_REACHED) are shifted up by ``Personality.seq_offset`` and the release's
DO_SET_MISSION_CURRENT seq down by it, so the lifecycle above reads the same for both.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np

from sitl_sim.core.batch import DEFAULT_MAX_STEPS
from sitl_sim.core.spec import World
from sitl_sim.vehicle.fieldtour import FieldTour, Loiter, PoseSample
from sitl_sim.vehicle.geo import Origin
from sitl_sim.vehicle.mission_client import MissionDownload
from sitl_sim.vehicle.mission_items import MissionItem
from sitl_sim.vehicle.outgoing import Outgoing, statustext
from sitl_sim.vehicle.params import text_field
from sitl_sim.vehicle.personality import ARDUPLANE, PX4, Personality
from sitl_sim.vehicle.radio import RADIO_COMPONENT, FerryRadio, RadioTourReport, node_component
from sitl_sim.vehicle.telemetry import component_heartbeat
from sitl_sim.vehicle.tourflight import is_tour_mission, tour_inputs

__all__ = ["AUTOPILOT", "US", "FieldCompanion", "Release", "Sends", "flavour_of"]

log = logging.getLogger(__name__)

US = (1, RADIO_COMPONENT)
AUTOPILOT = (1, 1)
_AUTO = 10
"""ArduPlane's AUTO: the internal mode ``Personality.mode_of_custom`` maps PX4's AUTO.MISSION to."""
_ARMED = 128
_SET_CURRENT = 224
_HEARTBEAT_S = 1.0
_SET_INTERVAL = 511
STREAMS_US = {33: 100_000.0, 30: 100_000.0}
"""GLOBAL_POSITION_INT and ATTITUDE every 100 ms (10 Hz): the field steps on the world's Δt
grid (0.25 s at field scale) and ArduPlane's default on a port is 1 Hz (SRn_POSITION)."""
FIELD_LOCK = "FIELD_LOCK"
"""NAMED_VALUE_INT name by which ``serve --no-field`` asks for FIELD_STEP acknowledgements."""
_LOCK_HEARD_S = 3.0
"""FIELD_STEP is sent while the last FIELD_LOCK is at most this old [s wall]."""


def flavour_of(mav_autopilot: int, current: Personality) -> Personality:
    """The flavour a HEARTBEAT.autopilot announces: 12 PX4, 3 ArduPlane, anything else keeps."""
    return {PX4.mav_autopilot: PX4, ARDUPLANE.mav_autopilot: ARDUPLANE}.get(mav_autopilot, current)


@dataclass(slots=True)
class Sends:
    """Messages for each link."""

    autopilot: list[Outgoing] = field(default_factory=list)
    gcs: list[Outgoing] = field(default_factory=list)

    def add(self, other: Sends) -> Sends:
        """Append another batch (in order)."""
        self.autopilot += other.autopilot
        self.gcs += other.gcs
        return self


class Release:
    """DO_SET_MISSION_CURRENT with COMMAND_ACK check: re-sent every ``retry_s``, ``tries`` sends.

    A refusal (result ≠ ACCEPTED) or no ACK after the last try is reported to the GCS with a
    STATUSTEXT; seeing the target item current (MISSION_CURRENT) also settles it.
    """

    def __init__(self, *, clock: Callable[[], float], retry_s: float = 0.5, tries: int = 4) -> None:
        self._clock = clock
        self._retry_s = retry_s
        self._tries = tries
        self.target_seq: int | None = None
        """Internal (ArduPlane) seq asked for; None when settled."""
        self.seq_offset = 0
        """Internal seq − wire seq of the autopilot (1 for PX4)."""
        self._sent = 0
        self._last_s = 0.0
        self.failures = 0

    def start(self, seq: int) -> Sends:
        """Ask the autopilot to make internal ``seq`` current (sent as ``seq − seq_offset``)."""
        self.target_seq, self._sent = seq, 0
        return Sends(autopilot=[self._command()])

    def _command(self) -> Outgoing:
        # Only called while a target is pending (start, or a retry of it).
        assert self.target_seq is not None
        self._sent += 1
        self._last_s = self._clock()
        return Outgoing(
            name="command_long",
            component=RADIO_COMPONENT,
            fields={
                "target_system": AUTOPILOT[0],
                "target_component": AUTOPILOT[1],
                "command": _SET_CURRENT,
                "confirmation": self._sent - 1,
                "param1": float(self.target_seq - self.seq_offset),
                "param2": 0.0,
                "param3": 0.0,
                "param4": 0.0,
                "param5": 0.0,
                "param6": 0.0,
                "param7": 0.0,
            },
        )

    def seen_current(self, seq: int) -> None:
        """MISSION_CURRENT (internal seq) reached the target: done even if the ACK was lost."""
        if self.target_seq is not None and seq >= self.target_seq:
            self.target_seq = None

    def on_ack(self, msg: object) -> Sends:
        """A COMMAND_ACK addressed to us."""
        command = int(msg.command)  # type: ignore[attr-defined]
        if self.target_seq is None or command != _SET_CURRENT:
            return Sends()
        seq, self.target_seq = self.target_seq, None
        result = int(msg.result)  # type: ignore[attr-defined]
        if result == 0:
            return Sends()
        self.failures += 1
        return Sends(gcs=[_warn(f"field: set current {seq} refused (result {result})")])

    def poll(self) -> Sends:
        """Re-send, or give up with a STATUSTEXT."""
        if self.target_seq is None or self._clock() - self._last_s < self._retry_s:
            return Sends()
        if self._sent >= self._tries:
            seq, self.target_seq = self.target_seq, None
            self.failures += 1
            return Sends(gcs=[_warn(f"field: set current {seq}: no COMMAND_ACK")])
        return Sends(autopilot=[self._command()])


def _warn(text: str) -> Outgoing:
    return statustext(text, component=RADIO_COMPONENT)


@dataclass(slots=True)
class _Start:
    """A tour asked for (MISSION_CURRENT 1), waiting for the aircraft to leave a."""

    download_version: int
    anchor: PoseSample | None = None
    left_a: bool = False
    buffered: list[PoseSample] = field(default_factory=list)


class FieldCompanion:
    """The radio, the nodes and the field of ``ferry-sitl field``.

    Parameters
    ----------
    world : World
        The truth of the field; its origin frames the autopilot's lat/lon.
    origin : Origin
        WGS84 origin of the world's ENU frame (the autopilot's home in our SITL).
    seed : int
        Tour draws come from ``default_rng([seed, TOUR_ID])``, as in ``serve``.
    clock : callable () -> float
        Monotonic wall time [s] (heartbeats, retries, report re-sends).
    """

    def __init__(
        self,
        world: World,
        origin: Origin,
        *,
        seed: int,
        clock: Callable[[], float],
        max_steps: int = DEFAULT_MAX_STEPS,
    ) -> None:
        self.world = world
        self.origin = origin
        self.seed = seed
        self.max_steps = max_steps
        self.radio = FerryRadio(world, clock=clock)
        self.download = MissionDownload(us=US, autopilot=AUTOPILOT, clock=clock)
        self.release = Release(clock=clock)
        self.components = [RADIO_COMPONENT] + [node_component(j) for j in range(len(world.nodes))]
        self.tour: FieldTour | None = None
        self.last_report: RadioTourReport | None = None
        self._clock = clock
        self._items: tuple[MissionItem, ...] = ()
        self._seq = -1
        self._total = -1
        self._armed_auto = False
        self.flavour: Personality = ARDUPLANE
        """The autopilot's wire face, from its HEARTBEAT."""
        self._attitude = (0.0, 0.0)
        self._last: PoseSample | None = None
        self._start: _Start | None = None
        self._end_pending = False
        self._next_hb_s = -math.inf
        self._lock_heard_s = -math.inf
        self._rates_acked = 0
        """SET_MESSAGE_INTERVAL requests ACCEPTED so far (re-asked at 1 Hz until all are)."""
        self.step_acks = 0
        """FIELD_STEP acknowledgements sent (only to an autopilot that asked: FIELD_LOCK)."""

    # ---------------------------------------------------------------- GCS face
    def on_gcs(self, msg: object) -> list[Outgoing]:
        """Params, report messages and node-info requests addressed to the radio or a node."""
        if getattr(msg, "target_system", None) not in (0, 1):
            return []
        comp = int(getattr(msg, "target_component", 0))
        out = self.radio.on_message(msg) if comp in (0, RADIO_COMPONENT) else []
        return out + self.radio.on_node_message(comp, msg)

    def poll(self) -> Sends:
        """Heartbeats (1 Hz on both links), retries, report re-sends."""
        now_s = self._clock()
        sends = Sends(autopilot=self.download.poll(), gcs=self.radio.poll())
        sends.add(self.release.poll())
        if now_s >= self._next_hb_s:
            self._next_hb_s = now_s + _HEARTBEAT_S
            sends.autopilot.append(component_heartbeat(RADIO_COMPONENT))
            sends.autopilot += self._stream_requests()
            sends.gcs += [component_heartbeat(c) for c in self.components]
        return sends

    def connect(self) -> Sends:
        """First contact: announce ourselves, ask for the pose streams, learn the mission."""
        return Sends(
            autopilot=[
                component_heartbeat(RADIO_COMPONENT),
                *self._stream_requests(),
                *self.download.start(),
            ]
        )

    def _stream_requests(self) -> list[Outgoing]:
        """SET_MESSAGE_INTERVAL for the pose streams, until the autopilot has accepted them."""
        if self._rates_acked >= len(STREAMS_US):
            return []
        return [
            Outgoing(
                name="command_long",
                component=RADIO_COMPONENT,
                fields={
                    "target_system": AUTOPILOT[0],
                    "target_component": AUTOPILOT[1],
                    "command": _SET_INTERVAL,
                    "confirmation": 0,
                    "param1": float(msg_id),
                    "param2": interval_us,
                    "param3": 0.0,
                    "param4": 0.0,
                    "param5": 0.0,
                    "param6": 0.0,
                    "param7": 0.0,
                },
            )
            for msg_id, interval_us in STREAMS_US.items()
        ]

    # ---------------------------------------------------------------- autopilot face
    def on_autopilot(self, msg: object) -> Sends:
        """One message from the autopilot link."""
        src = (msg.get_srcSystem(), msg.get_srcComponent())  # type: ignore[attr-defined]
        if src != AUTOPILOT:
            return Sends()
        kind = msg.get_type()  # type: ignore[attr-defined]
        if kind in ("MISSION_COUNT", "MISSION_ITEM_INT"):
            return Sends(autopilot=self.download.on_message(msg)).add(self._maybe_begin())
        if kind == "COMMAND_ACK":
            if (msg.target_system, msg.target_component) != US:  # type: ignore[attr-defined]
                return Sends()
            if int(msg.command) == _SET_INTERVAL:  # type: ignore[attr-defined]
                result = int(msg.result)  # type: ignore[attr-defined]
                log.info("SET_MESSAGE_INTERVAL answered %d (0 = accepted)", result)
                self._rates_acked += result == 0
                return Sends()
            return self.release.on_ack(msg)
        handler = _HANDLERS.get(kind)
        return Sends() if handler is None else handler(self, msg)

    def _on_heartbeat(self, msg: object) -> Sends:
        self.flavour = flavour_of(int(msg.autopilot), self.flavour)  # type: ignore[attr-defined]
        self.release.seq_offset = self.flavour.seq_offset
        armed = bool(msg.base_mode & _ARMED)  # type: ignore[attr-defined]
        mode = self.flavour.mode_of_custom(int(msg.custom_mode))  # type: ignore[attr-defined]
        self._armed_auto = armed and mode == _AUTO
        if self.tour is not None and not self._armed_auto:
            if armed and (self._end_pending or self._seq == len(self._items) - 1):
                # ArduPlane's own RTL at the mission's end: c was current, the tour is done.
                return self._finish(reached_end=True)
            return self._finish(reached_end=False, why="autopilot left AUTO or disarmed")
        return Sends()

    def _on_named_int(self, msg: object) -> Sends:
        if text_field(msg.name) == FIELD_LOCK:  # type: ignore[attr-defined]
            self._lock_heard_s = self._clock()
        return Sends()

    @property
    def lock_step(self) -> bool:
        """The autopilot is ``serve --no-field`` asking for FIELD_STEP (heard recently)."""
        return self._clock() - self._lock_heard_s <= _LOCK_HEARD_S

    def _on_current(self, msg: object) -> Sends:
        seq = int(msg.seq) + self.flavour.seq_offset  # type: ignore[attr-defined]
        total = int(msg.total)  # type: ignore[attr-defined]
        sends = Sends()
        if total != self._total and self._total != -1 and self.tour is None:
            # Another mission. ArduPlane keeps its current index across an upload (item 1 of a
            # takeoff-only mission stays current when the tour arrives): a start seen on the
            # old mission is forgotten, and the new one's seq 1 is a new start.
            log.debug("mission changed (total %d -> %d) at seq %d", self._total, total, seq)
            self._start, self._seq = None, -1
            sends.autopilot += self.download.start()
        self._total = total
        if seq == self._seq:
            return sends
        previous, self._seq = self._seq, seq
        log.debug("current item %d -> %d (total %d)", previous, seq, total)
        self.release.seen_current(seq)
        if seq == 1:
            if self.tour is not None:
                sends.add(self._finish(reached_end=False, why="tour restarted"))
            self._start = _Start(download_version=self.download.version)
        elif previous == 1 and self._start is not None:
            # The aircraft left a. The tour is the mission the autopilot flies NOW: download it
            # afresh (poses are buffered meanwhile), whatever was read before.
            self._start.left_a = True
            self._start.anchor = self._last
            self._start.download_version = self.download.version
            sends.autopilot += self.download.start()
        if self.tour is not None:
            self.tour.set_item(seq)
        return sends

    def _on_reached(self, msg: object) -> Sends:
        seq = int(msg.seq) + self.flavour.seq_offset  # type: ignore[attr-defined]
        if self.tour is not None and seq == len(self._items) - 1:
            self._end_pending = True
        return Sends()

    def _on_attitude(self, msg: object) -> Sends:
        self._attitude = (float(msg.yaw), float(msg.roll))  # type: ignore[attr-defined]
        return Sends()

    def _on_position(self, msg: object) -> Sends:
        t_ms = int(msg.time_boot_ms)  # type: ignore[attr-defined]
        x_m, y_m = self.origin.from_e7(int(msg.lat), int(msg.lon))  # type: ignore[attr-defined]
        sample = PoseSample(
            time_s=t_ms * 1e-3,
            x_m=x_m,
            y_m=y_m,
            z_m=int(msg.relative_alt) * 1e-3,  # type: ignore[attr-defined]
            heading_rad=self._attitude[0],
            roll_rad=self._attitude[1],
        )
        last = self._last
        if last is not None and (
            sample.time_s < last.time_s
            or (sample.time_s == last.time_s and (sample.x_m, sample.y_m) == (last.x_m, last.y_m))
        ):
            return Sends()  # a periodic repeat of a pose already seen
        self._last = sample
        if last is not None and sample.time_s == last.time_s:
            # Moved without time passing: the bundled SITL puts the aircraft at a when a tour
            # starts. The new place replaces the old (the tour starts there), nothing is flown.
            if self.tour is not None:
                self.tour.replace_last(sample)
            return Sends()
        start = self._start
        if start is not None and start.left_a:
            start.buffered.append(sample)
            return self._maybe_begin()
        sends = self._use(sample) if self.tour is not None else Sends()
        return sends.add(Sends(autopilot=self._step_ack(sample)))

    # ---------------------------------------------------------------- tours
    def _maybe_begin(self) -> Sends:
        start = self._start
        if start is None or not start.left_a or self.download.busy:
            return Sends()
        self._start = None
        if self.download.version == start.download_version:
            # The download was given up: no field tour, and the autopilot must not wait for us.
            log.warning("mission download failed; no field tour")
            sends = Sends(gcs=[_warn("field: mission download failed; no field tour")])
        else:
            sends = self._begin(start)
        for sample in start.buffered:
            if self.tour is not None:
                sends.add(self._use(sample))
            sends.autopilot += self._step_ack(sample)
        return sends

    def _begin(self, start: _Start) -> Sends:
        items = self._internal_items(self.download.items or ())
        if (
            start.anchor is None
            or not is_tour_mission(items)
            or len(items) - 3 > len(self.radio.nodes)
        ):
            log.warning("not a ferry tour mission (%d items); no field tour", len(items))
            return Sends(gcs=[_warn("field: not a ferry tour mission; no field tour")])
        world, plan = tour_inputs(self.world, self.origin, items, self.radio)
        r_m = world.aircraft.turn_radius_m
        loiters = {
            2 + k: Loiter(
                centre_m=(float(wp[0]), float(wp[1])),
                radius_m=max(abs(float(items[2 + k].param3)), r_m),
                node=int(plan.served_node[k]),
            )
            for k, wp in enumerate(plan.waypoints_m)
        }
        tour_id = self.radio.tour_id()
        self._items, self._end_pending = items, False
        self.tour = FieldTour(
            world,
            plan,
            loiters=loiters,
            rng=np.random.default_rng([self.seed, tour_id]),
            anchor=start.anchor,
            seq=self._seq,
            tour_id=tour_id,
            max_steps=self.max_steps,
        )
        log.info(
            "tour %d started at (%.1f, %.1f) m, item %d current; loiters %s",
            tour_id,
            start.anchor.x_m,
            start.anchor.y_m,
            self._seq,
            {
                k: (round(v.centre_m[0], 1), round(v.centre_m[1], 1), v.radius_m, v.node)
                for k, v in loiters.items()
            },
        )
        return Sends()

    def _internal_items(self, items: tuple[MissionItem, ...]) -> tuple[MissionItem, ...]:
        """The mission with home at index 0: PX4's gets a placeholder home (only 1.. are read)."""
        if self.flavour.home_item or not items:
            return items
        return (MissionItem(seq=0),) + tuple(replace(it, seq=it.seq + 1) for it in items)

    def _use(self, sample: PoseSample) -> Sends:
        tour = self.tour
        assert tour is not None
        sends = Sends()
        for action in tour.advance(sample):
            if action == "release":
                log.info(
                    "tour %d: release loiter %d at d = %.1f m", tour.tour_id, tour.seq, tour.flown_m
                )
                sends.add(self.release.start(tour.seq + 1))
            elif action == "abort":
                sends.add(self.release.start(len(self._items) - 1))
            else:
                return sends.add(self._finish(reached_end=False, why="step cap reached"))
        if self._end_pending:
            sends.add(self._finish(reached_end=True))
        return sends

    def _finish(self, *, reached_end: bool, why: str = "") -> Sends:
        tour, self.tour = self.tour, None
        assert tour is not None
        tour.reached_end = reached_end
        report = self.last_report = tour.report()
        log.info(
            "tour %d %s: %.1f m, %d steps%s",
            tour.tour_id,
            "completed" if reached_end and not tour.aborted else "aborted",
            tour.flown_m,
            tour.steps,
            f" ({why})" if why else "",
        )
        sends = Sends(gcs=self.radio.finish(report))
        if why:
            sends.gcs.append(_warn(f"field: tour {tour.tour_id} aborted: {why}"))
        return sends

    def _step_ack(self, sample: PoseSample) -> list[Outgoing]:
        """FIELD_STEP for ``sample``, only to an autopilot that asked for them."""
        if not self.lock_step:
            return []
        self.step_acks += 1
        t_ms = int(round(sample.time_s * 1e3))
        return [
            Outgoing(
                name="named_value_int",
                component=RADIO_COMPONENT,
                fields={"time_boot_ms": t_ms, "name": b"FIELD_STEP", "value": t_ms},
            )
        ]


_HANDLERS: dict[str, Callable[[FieldCompanion, object], Sends]] = {
    "HEARTBEAT": FieldCompanion._on_heartbeat,
    "MISSION_CURRENT": FieldCompanion._on_current,
    "MISSION_ITEM_REACHED": FieldCompanion._on_reached,
    "ATTITUDE": FieldCompanion._on_attitude,
    "GLOBAL_POSITION_INT": FieldCompanion._on_position,
    "NAMED_VALUE_INT": FieldCompanion._on_named_int,
}
