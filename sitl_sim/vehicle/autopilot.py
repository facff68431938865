"""The simulated ArduPlane-like autopilot (system 1, component 1), sans-I/O.

On the wire it is ArduPlane or PX4 (``personality``): inside, modes are ArduPlane numbers and
the mission keeps home at index 0 either way; the personality translates modes and seqs.

It holds the mode, the arming state, the mission (``MissionServer``), and the aircraft pose; it
answers commands with COMMAND_ACK and flies one simulated step per ``step()``. A ferry tour
(mission = home, a, loiters, c) in serve mode is flown by a ``TourRun`` from ``tour_factory``
(the core's tour step API with the sensor field); anything else by the ``Executor``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

from sitl_sim.core.batch import DEFAULT_MAX_STEPS
from sitl_sim.core.spec import AircraftSpec
from sitl_sim.vehicle.executor import Executor
from sitl_sim.vehicle.geo import Origin
from sitl_sim.vehicle.mission_items import CMD, MissionItem
from sitl_sim.vehicle.mission_server import MissionServer
from sitl_sim.vehicle.navigator import Pose, circle_step, goto_step
from sitl_sim.vehicle.outgoing import Outgoing, Source, statustext
from sitl_sim.vehicle.personality import ARDUPLANE, Personality

__all__ = ["MODES", "Autopilot", "Boot", "TourRun"]

MODES = {"MANUAL": 0, "AUTO": 10, "RTL": 11, "LOITER": 12, "GUIDED": 15}
AUTO, RTL, LOITER, GUIDED = 10, 11, 12, 15
_ACCEPTED, _DENIED, _UNSUPPORTED, _FAILED = 0, 2, 3, 4
_MISSION_MSG = {
    "MISSION_COUNT",
    "MISSION_ITEM_INT",
    "MISSION_ITEM",
    "MISSION_REQUEST_LIST",
    "MISSION_REQUEST_INT",
    "MISSION_REQUEST",
    "MISSION_CLEAR_ALL",
    "MISSION_ACK",
}


class TourRun(Protocol):
    """A ferry tour in flight, stepped by the autopilot (see ``tourflight``)."""

    pose: Pose
    seq: int
    """Mission item the aircraft flies to now."""

    def step(self) -> tuple[list[int], bool]:
        """One Δt; returns (items completed this step, tour finished)."""
        ...

    def close(self, *, aborted: bool) -> list[Outgoing]:
        """End the tour (finished or aborted) and return the radio's report messages."""
        ...


TourFactory = Callable[[tuple[MissionItem, ...], Pose], "TourRun | None"]


@dataclass(frozen=True, slots=True, kw_only=True)
class Boot:
    """How the autopilot comes up and circles (ArduPlane 4.6.2, docs/SITL.md); off by default.

    ArduPlane needs ≈ 23 s of simulated time after boot before its pre-arm checks pass (GPS
    fix, EKF), refuses a MISSION_COUNT for about a second after boot, and starts on the ground:
    armed in AUTO it only moves on a NAV_TAKEOFF. Times here are wall seconds from start.
    """

    prearm_delay_s: float = 0.0
    """ARM is refused (FAILED, "PreArm: ..." STATUSTEXT) and SYS_STATUS shows the pre-arm bit
    unhealthy until this long after start."""
    count_refused_s: float = 0.0
    """MISSION_COUNT is answered NO_SPACE until this long after start."""
    on_ground: bool = False
    """Start on the ground at home height (relative altitude 0), airborne only after a
    NAV_TAKEOFF flown armed in AUTO; otherwise armed in AUTO it stays where it is."""
    loiter_widen: float = 1.0
    """Fly loiter circles (executor flights: ``--no-field``) at this many times the commanded
    radius; ArduPlane 4.6.2 flew 51 m on 75.7 m at 26 m/s (1.47). 1 = the paper's circle."""


class Autopilot:
    """Modes, arming, commands, mission, flight.

    Parameters
    ----------
    spec : AircraftSpec
        The aircraft (Δt, speed, ω).
    origin : Origin
        Home and the ENU frame.
    start_m : tuple of float
        Where the aircraft waits before the first tour [m].
    clock : callable () -> float
        Wall clock [s] for protocol timeouts.
    tour_factory : callable, optional
        Gives a ``TourRun`` for a ferry-tour mission, or None to fly it item by item.
    personality : Personality
        ArduPlane (default) or PX4 on the wire (``personality.py``).
    boot : Boot
        Pre-arm delay, refused COUNT after boot, start on the ground (all off by default).
    """

    def __init__(
        self,
        spec: AircraftSpec,
        origin: Origin,
        *,
        start_m: tuple[float, float],
        clock: Callable[[], float],
        tour_factory: TourFactory | None = None,
        personality: Personality = ARDUPLANE,
        boot: Boot | None = None,
    ) -> None:
        self.spec = spec
        self.origin = origin
        self.personality = personality
        self.boot = boot or Boot()
        self._clock = clock
        self._ready_s = clock() + self.boot.prearm_delay_s
        self._off = personality.seq_offset
        self.mission = MissionServer(
            home=self._home_item,
            clock=clock,
            retry_s=personality.upload_retry_s,
            abandon_s=personality.upload_timeout_s,
            home_item=personality.home_item,
            legacy_request=personality.legacy_upload_request,
            arduplane_storage=personality.whole_metre_radii,
            reack_last_item=personality.reacks_last_item,
            arduplane_protocol=personality.arduplane_mission_protocol,
            busy_until_s=clock() + self.boot.count_refused_s,
        )
        self.mode = LOITER
        self.armed = False
        self.airborne = not self.boot.on_ground
        """False until a NAV_TAKEOFF is flown when the autopilot booted on the ground."""
        self.pose = Pose(x_m=start_m[0], y_m=start_m[1], heading_rad=0.0, speed_mps=spec.speed_mps)
        self.time_s = 0.0
        """Simulated time since start [s]."""
        self._tour_factory = tour_factory
        self._exec = Executor(self.mission.items, origin, spec, loiter_widen=self.boot.loiter_widen)
        self._tour: TourRun | None = None
        self._mission_version = self.mission.version
        self._loiter_centre_m = start_m
        self._start_events: list[int] = []
        self.max_steps = DEFAULT_MAX_STEPS
        """Step cap of one tour or mission flight, as the core's ``fly_tours`` (gap: a loiter
        whose node never completes would otherwise circle for ever)."""
        self.pose_each_step = False
        """Append ATTITUDE + GLOBAL_POSITION_INT to every step's output (``--no-field``: a field
        companion must see the pose at every Δt of simulated time, at any speed-up)."""
        self.flight_steps = 0
        """Steps since the current tour/mission started (the step cap counts these)."""
        self.intervals_us: dict[int, float] = {}
        """SET_MESSAGE_INTERVAL requests (msg id -> µs, −1 off); the run loop's streams read
        them."""
        self.message_by_id: Callable[[int], list[Outgoing]] | None = None
        """Set by the run loop: the message for a REQUEST_MESSAGE id (telemetry knows how)."""

    # ---------------------------------------------------------------- state
    @property
    def current_seq(self) -> int:
        """MISSION_CURRENT.seq: the item flown to now (last item once complete).

        Right after a tour start the aircraft sits at a (item 1) until the first step reaches it,
        so seq reads 1 then (ArduPilot: 1 while flying to the first waypoint); a field companion
        sees the 1 -> 2 change as "the aircraft left a".
        """
        if self._start_events:
            return 1
        if self._tour is not None:
            return self._tour.seq
        return self._exec.current

    @property
    def mission_state(self) -> int:
        """MISSION_STATE: 1 none, 2 not started, 3 active, 5 complete."""
        if len(self.mission.items) <= 1:
            return 1
        if self._exec.finished and self._tour is None:
            return 5
        return 3 if (self.mode == AUTO and self.armed) else 2

    @property
    def flying(self) -> bool:
        """Simulated time runs only while armed."""
        return self.armed

    @property
    def touring(self) -> bool:
        """A ferry tour is in flight."""
        return self._tour is not None

    def _home_item(self) -> MissionItem:
        return MissionItem(
            seq=0,
            frame=0,
            command=CMD.NAV_WAYPOINT,
            current=0,
            x=self.origin.lat_e7,
            y=self.origin.lon_e7,
            z=self.origin.alt_m,
        )

    # ---------------------------------------------------------------- input
    def on_message(self, msg: object, src: Source) -> list[Outgoing]:
        """Handle a message addressed to the autopilot."""
        kind = msg.get_type()  # type: ignore[attr-defined]
        if kind in _MISSION_MSG:
            out = self.mission.on_message(msg, src)
            return out + self._check_mission_change()
        if kind in ("COMMAND_LONG", "COMMAND_INT"):
            return self._on_command(msg, src, kind)
        if kind == "SET_MODE":
            mode = self.personality.mode_of_custom(int(msg.custom_mode))  # type: ignore[attr-defined]
            return self._set_mode(mode)[1]
        if kind == "MISSION_SET_CURRENT":
            # No COMMAND_ACK for the legacy message: MISSION_CURRENT is its answer (ArduPilot),
            # also after a refusal, with the STATUSTEXT saying why.
            seq = int(msg.seq) + self._off  # type: ignore[attr-defined]
            result, out = self._set_current(seq)
            return out if result == _ACCEPTED else [*out, self.mission_current()]
        return []

    def poll(self) -> list[Outgoing]:
        """Protocol timeouts."""
        return self.mission.poll() + self._check_mission_change()

    def _check_mission_change(self) -> list[Outgoing]:
        if self.mission.version == self._mission_version:
            return []
        self._mission_version = self.mission.version
        # ArduPlane keeps a completed mission complete when new items arrive: armed in AUTO
        # it goes on circling and the new mission waits for an explicit start (AUTO entered,
        # MISSION_START, set-current in AUTO) instead of being flown at once.
        # Its MISSION_CURRENT keeps showing the old mission's current index then (item 1 of a
        # finished takeoff-only mission stays current when the tour arrives, docs/SITL.md).
        complete = self._exec.finished and self._tour is None
        shown = self._exec.current if complete and self.personality.keeps_current_index else None
        out = self._end_tour(aborted=True)
        items = self.mission.items
        self._exec = Executor(
            items,
            self.origin,
            self.spec,
            start_seq=len(items) if complete else 1,
            shown_seq=None if shown is None else min(shown, max(len(items) - 1, 0)),
            loiter_widen=self.boot.loiter_widen,
        )
        return out + [self.mission_current()]

    def _on_command(self, msg: object, src: Source, kind: str) -> list[Outgoing]:
        cmd = int(msg.command)  # type: ignore[attr-defined]
        p = [float(getattr(msg, f"param{i}")) for i in range(1, 5)]
        handler = _COMMANDS.get(cmd)
        result, out = (_UNSUPPORTED, []) if handler is None else handler(self, p, msg)
        ack = Outgoing(
            name="command_ack",
            fields={
                "command": cmd,
                "result": result,
                "target_system": src[0],
                "target_component": src[1],
            },
        )
        return [ack, *out]

    # ---------------------------------------------------------------- commands
    @property
    def prearm_ok(self) -> bool:
        """The (simulated) pre-arm checks pass: ``Boot.prearm_delay_s`` after start."""
        return self._clock() >= self._ready_s

    def _arm(self, p: list[float], msg: object) -> tuple[int, list[Outgoing]]:
        if p[0] == 1.0:
            if not self.armed and not self.prearm_ok:
                return _FAILED, [statustext("PreArm: waiting for the EKF (simulated boot)")]
            self.armed = True
            return _ACCEPTED, self._maybe_start()
        if p[0] == 0.0:
            out = self._end_tour(aborted=True)
            self.armed = False
            return _ACCEPTED, out
        return _DENIED, [statustext("arm: param1 must be 0 or 1")]

    def _set_mode(self, custom_mode: int) -> tuple[int, list[Outgoing]]:
        if custom_mode not in MODES.values():
            return _DENIED, [statustext(f"mode {custom_mode} not supported")]
        out: list[Outgoing] = []
        if custom_mode != AUTO:
            out = self._end_tour(aborted=True)
        elif self.mode != AUTO and self._exec.finished and len(self.mission.items) > 1:
            # Entering AUTO with the mission complete restarts it (ArduPilot's resume()).
            self._exec.set_current(1)
        self.mode = custom_mode
        self._loiter_centre_m = (self.pose.x_m, self.pose.y_m)
        return _ACCEPTED, out + self._maybe_start()

    def _do_set_mode(self, p: list[float], msg: object) -> tuple[int, list[Outgoing]]:
        return self._set_mode(self.personality.mode_of_command(p[1], p[2]))

    def _mission_start(self, p: list[float], msg: object) -> tuple[int, list[Outgoing]]:
        if len(self.mission.items) <= 1:
            return _DENIED, [statustext("no mission")]
        out = self._end_tour(aborted=True)
        self._exec.set_current(max(1, int(p[0]) + self._off))
        self.mode, self.armed = AUTO, True
        return _ACCEPTED, out + self._maybe_start(force=True)

    def _do_set_current(self, p: list[float], msg: object) -> tuple[int, list[Outgoing]]:
        return self._set_current(self.current_seq if p[0] == -1.0 else int(p[0]) + self._off)

    def _set_current(self, seq: int) -> tuple[int, list[Outgoing]]:
        if not 1 <= seq < len(self.mission.items):
            return _DENIED, [statustext(f"set current {seq}: out of range")]
        out: list[Outgoing] = []
        if self._tour is not None and seq == self._tour.seq + 1:
            # An external release of the loiter flown now (field mode): hand over to the executor.
            self._exec.set_current(self._tour.seq)
            out += self._end_tour(aborted=True)
        elif self._tour is not None:
            out += self._end_tour(aborted=True)
        self._exec.set_current(seq)
        out += self._maybe_start() if seq == 1 else []
        return _ACCEPTED, [*out, self.mission_current()]

    def _rtl(self, p: list[float], msg: object) -> tuple[int, list[Outgoing]]:
        return self._set_mode(RTL)

    def _request_message(self, p: list[float], msg: object) -> tuple[int, list[Outgoing]]:
        out = self._message_by_id(int(p[0]))
        return (_ACCEPTED, out) if out else (_DENIED, [])

    def _capabilities(self, p: list[float], msg: object) -> tuple[int, list[Outgoing]]:
        return _ACCEPTED, self._message_by_id(148)

    def _home_cmd(self, p: list[float], msg: object) -> tuple[int, list[Outgoing]]:
        return _ACCEPTED, self._message_by_id(242)

    def _set_interval(self, p: list[float], msg: object) -> tuple[int, list[Outgoing]]:
        loop_hz = self.personality.loop_rate_hz
        interval_ms = max(int(p[1] // 1000), 1) if p[1] > 0 else 0
        if loop_hz and interval_ms and interval_ms * 800 < 1e6 / loop_hz:
            # ArduPilot's cap_message_interval: faster than 1.25 loop periods is refused.
            return _DENIED, [
                statustext(
                    f"Requested rate for message ID {int(p[0])} too fast. Increase SCHED_LOOP_RATE"
                )
            ]
        self.intervals_us[int(p[0])] = p[1]
        return _ACCEPTED, []

    def _message_by_id(self, msg_id: int) -> list[Outgoing]:
        if msg_id == 42:
            return [self.mission_current()]
        return self.message_by_id(msg_id) if self.message_by_id is not None else []

    # ---------------------------------------------------------------- tours
    def _maybe_start(self, *, force: bool = False) -> list[Outgoing]:
        # A tour starts when the aircraft is armed in AUTO at item 1 and none is flying.
        if not (self.armed and self.mode == AUTO and self._tour is None):
            return []
        if not force and self._exec.seq != 1:
            return []
        items = self.mission.items
        if len(items) < 2:
            return []
        if not self.airborne and items[1].command != CMD.NAV_TAKEOFF:
            return []  # on the ground, throttle held: only a takeoff gets it going
        self._exec = Executor(items, self.origin, self.spec, loiter_widen=self.boot.loiter_widen)
        self._put_at_start(items)
        self.flight_steps = 0
        if self._tour_factory is not None:
            self._tour = self._tour_factory(items, self.pose)
        return [self.mission_current(), *self._pose_messages()]

    def _pose_messages(self) -> list[Outgoing]:
        if not self.pose_each_step or self.message_by_id is None:
            return []
        return self.message_by_id(30) + self.message_by_id(33)  # ATTITUDE, then GPI last

    def _put_at_start(self, items: tuple[MissionItem, ...]) -> None:
        # The base refuelled the aircraft: it starts at item 1 heading for the next item.
        start_m = self._exec.position_m(items[1], self.pose)
        nxt_m = self._exec.position_m(items[2], self.pose) if len(items) > 2 else start_m
        heading = math.atan2(nxt_m[0] - start_m[0], nxt_m[1] - start_m[1])
        self.pose = Pose(
            x_m=start_m[0], y_m=start_m[1], heading_rad=heading, speed_mps=self.spec.speed_mps
        )
        self._exec.set_current(2 if items[1].command == CMD.NAV_WAYPOINT else 1)
        self._start_events = [1] if items[1].command == CMD.NAV_WAYPOINT else []

    def _end_tour(self, *, aborted: bool) -> list[Outgoing]:
        tour, self._tour = self._tour, None
        return [] if tour is None else tour.close(aborted=aborted)

    # ---------------------------------------------------------------- flight
    def step(self) -> list[Outgoing]:
        """One simulated Δt; returns MISSION_ITEM_REACHED / MISSION_CURRENT / report messages."""
        if not self.armed:
            return []
        self.time_s += self.spec.dt_s
        if not self.airborne:
            flying_takeoff = (
                self.mode == AUTO
                and self._tour is None
                and not self._exec.finished
                and self.mission.items[self._exec.seq].command == CMD.NAV_TAKEOFF
            )
            if not flying_takeoff:
                return self._pose_messages()  # sits on the ground
            self.airborne = True
        reached, self._start_events = self._start_events, []
        out: list[Outgoing] = []
        ended: list[Outgoing] = []
        if self.mission_state == 3 or self._tour is not None:
            self.flight_steps += 1
            if self.flight_steps > self.max_steps:
                return self._cap_reached()
        if self._tour is not None:
            done, finished = self._tour.step()
            self.pose = self._tour.pose
            reached += done
            if finished:
                self._exec.set_current(len(self.mission.items))
                out += self._end_tour(aborted=False)
                ended = self._mission_end()
        else:
            was_finished = self._exec.finished
            reached += self._fly_mode()
            if self.mode == AUTO and self._exec.finished and not was_finished:
                ended = self._mission_end()
        events = [
            Outgoing(name="mission_item_reached", fields={"seq": s - self._off}) for s in reached
        ]
        # The pose comes last: a field companion treats GLOBAL_POSITION_INT as "end of step";
        # only the mode change at the mission's end (RTL) follows it.
        return (
            events
            + ([self.mission_current()] if reached else [])
            + out
            + self._pose_messages()
            + ended
        )

    def _mission_end(self) -> list[Outgoing]:
        """After the last item: ArduPlane switches itself to RTL (and circles home)."""
        if not self.personality.rtl_at_mission_end:
            return []
        self.mode = RTL
        return [self.heartbeat()]

    def _cap_reached(self) -> list[Outgoing]:
        # As fly_tours: a flight that hits the cap is aborted; the aircraft then circles home.
        out = self._end_tour(aborted=True)
        self._exec.set_current(len(self.mission.items))
        self.flight_steps = 0
        return [
            *out,
            statustext(f"flight aborted: step cap {self.max_steps} reached"),
            self.mission_current(),
            *self._pose_messages(),
        ]

    def _fly_mode(self) -> list[int]:
        home_m = (0.0, 0.0)
        r_m, cw = self.spec.turn_radius_m, self.spec.loiter_clockwise
        if self.mode == AUTO:
            self.pose, events = self._exec.step(self.pose, home_m)
            return events.reached
        if self.mode == RTL:
            far = math.hypot(self.pose.x_m, self.pose.y_m) > 2.0 * r_m
            self.pose = (
                goto_step(self.pose, home_m, self.spec, acceptance_m=r_m)[0]
                if far
                else circle_step(self.pose, home_m, r_m, clockwise=cw, spec=self.spec)
            )
        elif self.mode in (LOITER, GUIDED):
            self.pose = circle_step(
                self.pose, self._loiter_centre_m, r_m, clockwise=cw, spec=self.spec
            )
        else:
            ahead_m = (
                self.pose.x_m + 1e3 * math.sin(self.pose.heading_rad),
                self.pose.y_m + 1e3 * math.cos(self.pose.heading_rad),
            )
            self.pose = goto_step(self.pose, ahead_m, self.spec, acceptance_m=0.0)[0]
        return []

    def release_loiter(self) -> list[Outgoing]:
        """The field's data for the current NAV_LOITER_UNLIM are in: go on (executor flights)."""
        if (
            self._exec.finished
            or self.mission.items[self._exec.seq].command != CMD.NAV_LOITER_UNLIM
        ):
            return []
        seq = self._exec.release()
        return [
            Outgoing(name="mission_item_reached", fields={"seq": seq - self._off}),
            self.mission_current(),
        ]

    # ---------------------------------------------------------------- telemetry
    def mission_current(self) -> Outgoing:
        """MISSION_CURRENT now (total excludes home, as ArduPilot; PX4 has none to exclude)."""
        total = len(self.mission.items) - 1
        return Outgoing(
            name="mission_current",
            fields={
                "seq": max(self.current_seq - self._off, 0),
                "total": total if total > 0 else 65535,
                "mission_state": self.mission_state,
                "mission_mode": 1 if self.mode == AUTO else self.personality.idle_mission_mode,
            },
        )

    def heartbeat(self) -> Outgoing:
        """HEARTBEAT: fixed wing, ArduPilot (or PX4), custom mode, armed flag, status."""
        base = 1 | (128 if self.armed else 0) | (0 if self.mode == 0 else 4 | 8 | 16)
        return Outgoing(
            name="heartbeat",
            fields={
                "type": 1,
                "autopilot": self.personality.mav_autopilot,
                "base_mode": base,
                "custom_mode": self.personality.custom_mode(self.mode),
                "system_status": 4 if self.armed else 3,
                "mavlink_version": 3,
            },
        )

    @property
    def relative_alt_m(self) -> float:
        """Height above home [m]: the world's flight altitude, 0 on the ground."""
        return self.spec.altitude_m if self.airborne else 0.0


_COMMANDS: dict[int, Callable[..., tuple[int, list[Outgoing]]]] = {
    400: Autopilot._arm,
    176: Autopilot._do_set_mode,
    300: Autopilot._mission_start,
    224: Autopilot._do_set_current,
    20: Autopilot._rtl,
    512: Autopilot._request_message,
    520: Autopilot._capabilities,
    410: Autopilot._home_cmd,
    511: Autopilot._set_interval,
}
