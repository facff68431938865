"""``VehicleClient``: what the daemon calls to push, upload, start, follow and collect a tour.

One method per step of the tour lifecycle (docs/PROTOCOL.md): node discovery (which node id is
behind which component), node params (confirmed by echo), radio params (TOUR_ID last), mission
upload verified by read-back, start (AUTO + arm, or
MISSION_START when already armed in AUTO), follow (MISSION_CURRENT / MISSION_ITEM_REACHED with a
watchdog and heartbeat-loss detection), report (request, assemble, ACK). Every failure is a
``LinkError`` subclass whose message says in one line what went wrong.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import TypeVar

from ferry_gcs.errors import LinkError, LinkTimeout, MissionRejected, ProtocolViolation
from ferry_gcs.learning.trial import TourReport
from ferry_gcs.mavlink import commands
from ferry_gcs.mavlink.codec import (
    MAV_CMD_NAV_TAKEOFF,
    MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
    mismatches,
    vehicle_items,
)
from ferry_gcs.mavlink.flavour import Flavour, FlightMode, custom_mode, first_tour_seq, flavour_of
from ferry_gcs.mavlink.link import MavLink
from ferry_gcs.mavlink.machine import Machine, Timeouts
from ferry_gcs.mavlink.messages import (
    FerryTourNode,
    FerryTourReportAck,
    FerryTourSummary,
    GlobalPositionInt,
    Heartbeat,
    Message,
    MissionCurrent,
    MissionItemInt,
    MissionItemReached,
    StatusText,
    SysStatus,
    Target,
    from_target,
)
from ferry_gcs.mavlink.mission_protocol import (
    MAV_MISSION_DENIED,
    MissionClear,
    MissionDownload,
    MissionSetCurrent,
    MissionUpload,
)
from ferry_gcs.mavlink.nodes import NodeDirectory, NodeDiscovery
from ferry_gcs.mavlink.params import ParamFetchAll, ParamSetBatch
from ferry_gcs.mavlink.report import TourReportCollect

__all__ = [
    "NODE_COMPONENT_BASE",
    "RADIO_COMPONENT",
    "TourProgress",
    "VehicleClient",
    "node_component",
]

log = logging.getLogger(__name__)
R = TypeVar("R")

RADIO_COMPONENT = 191
NODE_COMPONENT_BASE = 25
MAV_MODE_FLAG_SAFETY_ARMED = 128
MISSION_STATE_ACTIVE = 3
MISSION_STATE_COMPLETE = 5
MAV_SYS_STATUS_PREARM_CHECK = 0x10000000
"""SYS_STATUS sensor bit of ArduPilot's pre-arm checks (healthy = they pass)."""
MAV_MISSION_NO_SPACE = 4
MAV_MISSION_OPERATION_CANCELLED = 15
MAV_RESULT_TEMPORARILY_REJECTED = 1
MAV_RESULT_FAILED = 4
ON_GROUND_ALT_M = 5.0
"""Disarmed and below this height above home [m]: the aircraft is on the ground."""
TAKEOFF_PITCH_DEG = 15.0
"""NAV_TAKEOFF param1, the minimum climb pitch [deg] (ArduPlane's usual value)."""
_FOLLOW_POLL_S = 0.25
_RETRY_PAUSE_S = 1.0
_SYS_STATUS_WAIT_S = 3.0
"""How long to wait for a first SYS_STATUS (before arming without knowing the pre-arm state) or
a first GLOBAL_POSITION_INT (before deciding whether a takeoff is needed) [s]."""


def node_component(node_index: int) -> int:
    """Component id of sensor node ``node_index`` (0-based, world order): 25 + j."""
    if not 0 <= node_index <= 255 - NODE_COMPONENT_BASE:
        raise ValueError(f"node index {node_index} has no component id")
    return NODE_COMPONENT_BASE + node_index


@dataclass(frozen=True, slots=True, kw_only=True)
class TourProgress:
    """What ``follow_tour`` saw of one tour."""

    reached: tuple[int, ...]
    """MISSION_ITEM_REACHED seqs, in arrival order."""
    last_seq: int
    """The tour's last item (end point c)."""
    ended_by: str
    """``item_reached``, ``mission_complete`` or ``tour_report``."""
    duration_s: float
    """Wall time spent following [s]."""


class VehicleClient:
    """The ground station's view of one ferry system (autopilot 1/1, radio 1/191, nodes 1/25+j)."""

    def __init__(
        self,
        link: MavLink,
        *,
        system: int = 1,
        autopilot_component: int = 1,
        radio_component: int = RADIO_COMPONENT,
        timeouts: Timeouts | None = None,
        transaction_timeout_s: float = 60.0,
        heartbeat_loss_s: float = 3.0,
        prearm_timeout_s: float = 60.0,
        busy_retry_s: float = 10.0,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.link = link
        self.autopilot = Target(system=system, component=autopilot_component)
        self.radio = Target(system=system, component=radio_component)
        self.timeouts = timeouts or Timeouts()
        self.transaction_timeout_s = transaction_timeout_s
        self.heartbeat_loss_s = heartbeat_loss_s
        self.prearm_timeout_s = prearm_timeout_s
        """Longest wait for the autopilot's pre-arm checks to pass before arming [s]."""
        self.busy_retry_s = busy_retry_s
        """How long a mission transfer the vehicle refuses as busy is retried, once a second
        [s]: NO_SPACE (ArduPlane settling after boot) or DENIED (another upload open, which
        ArduPilot drops 8 s after its last item)."""
        self._clock = clock
        self.last_heartbeat: Heartbeat | None = None
        self.last_sys_status: SysStatus | None = None
        self.last_position: GlobalPositionInt | None = None
        self.last_prearm_text = ""
        """The autopilot's latest "PreArm: …" STATUSTEXT (why it refuses to arm)."""
        self.flavour = Flavour.ARDUPILOT
        """Read from every autopilot HEARTBEAT (``autopilot`` 12 = PX4); ArduPilot until then."""
        self.mission_count: int | None = None
        self._acked_tours: set[int] = set()
        self._flight_log: list[Message] | None = None
        """Tour events (autopilot MISSION_CURRENT/ITEM_REACHED, radio report records) since
        ``start_tour``, kept by the listener: an event that arrives while another transaction
        reads the link (the start commands, their retries) is still seen by ``follow_tour`` and
        ``fetch_report`` instead of being waited for again (the radio re-sends only every 1 s)."""
        link.add_listener(self._observe)

    def _observe(self, msg: Message) -> None:
        if isinstance(msg, Heartbeat) and from_target(msg, self.autopilot):
            self.last_heartbeat = msg
            self.flavour = flavour_of(msg.autopilot)
        elif isinstance(msg, SysStatus) and from_target(msg, self.autopilot):
            self.last_sys_status = msg
        elif isinstance(msg, GlobalPositionInt) and from_target(msg, self.autopilot):
            self.last_position = msg
        elif (
            isinstance(msg, StatusText)
            and from_target(msg, self.autopilot)
            and msg.text.startswith("PreArm")
        ):
            self.last_prearm_text = msg.text
        elif (
            isinstance(msg, FerryTourSummary)
            and from_target(msg, self.radio)
            and msg.tour_id in self._acked_tours
            and msg.node_count > 0
        ):
            # Our ACK was lost and the radio is still re-sending: acknowledge again.
            self.link.send(
                FerryTourReportAck(
                    target_system=self.radio.system,
                    target_component=self.radio.component,
                    tour_id=msg.tour_id,
                )
            )
        if self._flight_log is not None and (
            (
                isinstance(msg, MissionCurrent | MissionItemReached)
                and from_target(msg, self.autopilot)
            )
            or (isinstance(msg, FerryTourSummary | FerryTourNode) and from_target(msg, self.radio))
        ):
            self._flight_log.append(msg)

    def _run(self, machine: Machine[R]) -> R:
        return self.link.run(machine, timeout_s=self.transaction_timeout_s)

    # -- listeners (the daemon's heartbeat watch and report-component check) -------------------
    def on_heartbeat(self, callback: Callable[[], None]) -> bool:
        """Call ``callback()`` on every HEARTBEAT of the autopilot; True (it is registered)."""

        def listener(msg: Message) -> None:
            if isinstance(msg, Heartbeat) and from_target(msg, self.autopilot):
                callback()

        self.link.add_listener(listener)
        return True

    def on_autopilot(self, callback: Callable[[Message], None]) -> bool:
        """Call ``callback(msg)`` on every message of the autopilot; True (it is registered)."""

        def listener(msg: Message) -> None:
            if from_target(msg, self.autopilot):
                callback(msg)

        self.link.add_listener(listener)
        return True

    def drain(self) -> None:
        """Read the packets the link already holds (the listeners see each), no waiting."""
        self.link.drain()

    def on_report_node(self, callback: Callable[[FerryTourNode], None]) -> bool:
        """Call ``callback(record)`` on every FERRY_TOUR_NODE of the ferry radio; True."""

        def listener(msg: Message) -> None:
            if isinstance(msg, FerryTourNode) and from_target(msg, self.radio):
                callback(msg)

        self.link.add_listener(listener)
        return True

    # -- connection ---------------------------------------------------------------------------
    def wait_vehicle(self, timeout_s: float) -> Heartbeat:
        """The autopilot's first HEARTBEAT; ``LinkTimeout`` when none comes within ``timeout_s``."""
        end_s = self._clock() + timeout_s
        while (remaining_s := end_s - self._clock()) > 0:
            msg = self.link.recv((Heartbeat,), remaining_s)
            if msg is not None and from_target(msg, self.autopilot):
                assert isinstance(msg, Heartbeat)
                return msg
        raise LinkTimeout(
            f"no HEARTBEAT from autopilot {self.autopilot.system}/"
            f"{self.autopilot.component} on {self.link.url} within {timeout_s:g} s"
        )

    def drain_link(self, limit: int = 100_000) -> int:
        """Read away everything buffered on the link now (at most ``limit`` packets)."""
        total = 0
        while total < limit and (n := self.link.drain(min(4096, limit - total))):
            total += n
        return total

    # -- nodes --------------------------------------------------------------------------------
    def discover_nodes(self) -> NodeDirectory | None:
        """Which node id is behind which node component (FERRY_NODE_INFO, ``nodes.py``).

        ``None`` when no component answered within the retries: the vehicle does not speak
        the message, and the caller falls back to node j = component 25 + j.
        """
        machine = NodeDiscovery(
            system=self.autopilot.system,
            timeouts=self.timeouts,
            reserved={
                self.autopilot.component: "the autopilot",
                self.radio.component: "the ferry radio",
            },
        )
        return self._run(machine)

    # -- params -------------------------------------------------------------------------------
    def push_params(self, component: int, values: Mapping[str, float]) -> dict[str, float]:
        """Set the params on ``component``, all sent at once, each confirmed by its echo."""
        target = Target(system=self.autopilot.system, component=component)
        machine = ParamSetBatch(values, target=target, timeouts=self.timeouts)
        return self._run(machine)

    def push_node_params(self, component: int, values: Mapping[str, float]) -> dict[str, float]:
        """Set a node's power-policy params (P_TARGET, RT_DB, SIGMA, PHI)."""
        return self.push_params(component, values)

    def push_radio_params(self, values: Mapping[str, float]) -> dict[str, float]:
        """Set the ferry radio's params; TOUR_ID goes last (it arms the next tour).

        The others go as one batch; TOUR_ID is sent once all of them are echoed.
        """
        confirmed = self.push_params(
            self.radio.component, {k: v for k, v in values.items() if k != "TOUR_ID"}
        )
        if "TOUR_ID" in values:
            confirmed |= self.push_params(self.radio.component, {"TOUR_ID": values["TOUR_ID"]})
        return confirmed

    def fetch_params(self, component: int) -> dict[str, float]:
        """Every param of ``component`` (PARAM_REQUEST_LIST)."""
        target = Target(system=self.autopilot.system, component=component)
        return self._run(ParamFetchAll(target=target, timeouts=self.timeouts))

    # -- mission ------------------------------------------------------------------------------
    def upload_mission(
        self, items: Sequence[MissionItemInt], *, verify: bool = True, param_tol: float = 1e-4
    ) -> tuple[MissionItemInt, ...]:
        """Upload ``items`` (home at seq 0, as ``tour_to_items`` makes them) in the vehicle's
        layout: as they are for ArduPilot, without seq 0 for PX4 (``codec.vehicle_items``).

        With ``verify`` read them back and compare (``ProtocolViolation``); returns what the
        vehicle holds, in its layout.
        """
        sent = vehicle_items(items, self.flavour)
        held = self._upload(sent, param_tol=param_tol)
        self.mission_count = len(sent)
        if not verify:
            return sent
        held = self.download_mission() if held is None else held
        diff = mismatches(sent, held, param_tol=param_tol, flavour=self.flavour)
        if diff:
            raise ProtocolViolation(
                f"mission read-back differs: {diff[0]}"
                + (f" (+{len(diff) - 1} more)" if len(diff) > 1 else "")
            )
        return held

    def _upload(
        self, sent: tuple[MissionItemInt, ...], *, param_tol: float = 1e-4
    ) -> tuple[MissionItemInt, ...] | None:
        """MissionUpload, retried while the vehicle says it is busy (`_while_busy`).

        When the final ACK was lost, the GCS re-sends the last item and ArduPlane, no longer
        receiving, answers it MISSION_ERROR whether it took the mission or not
        (`MissionUpload.confirmed` False): the mission is then read back, and uploaded once
        more if it is not ours. Returns that read-back (None when the ACK came).
        """

        def attempt() -> bool:
            machine = MissionUpload(sent, target=self.autopilot, timeouts=self.timeouts)
            self._run(machine)
            return machine.confirmed

        for again in (True, False):
            confirmed = self._while_busy(
                attempt,
                busy=(MAV_MISSION_NO_SPACE, MAV_MISSION_DENIED, MAV_MISSION_OPERATION_CANCELLED),
            )
            if confirmed:
                return None
            held = self.download_mission()
            if not mismatches(sent, held, param_tol=param_tol, flavour=self.flavour):
                log.info("mission upload: the final ACK was lost; the read-back shows it taken")
                return held
            log.warning("mission upload: the final ACK was lost and the mission not taken%s",
                        "; uploading again" if again else "")  # fmt: skip
        raise ProtocolViolation(
            "mission upload: twice the vehicle answered the re-sent last item ERROR without "
            "holding the mission"
        )

    def _while_busy(self, transfer: Callable[[], R], *, busy: tuple[int, ...]) -> R:
        """``transfer()``, once a second again while it is refused with a ``busy`` result, for
        ``busy_retry_s``; then the last refusal is raised (another result at once).

        ArduPlane 4.6 refuses a MISSION_COUNT with NO_SPACE for about a second after boot, and
        DENIES every download and another peer's upload while an upload is open, until 8 s
        after its last item (MissionItemProtocol's upload timeout): a ground station restarted
        mid-upload, the field's or a second GCS's transfer, or an intact MISSION_COUNT in line
        noise (the fuzz burst, docs/SITL.md) leaves one open. It then ends that upload with
        MISSION_ACK OPERATION_CANCELLED to the uploader's ids, which are ours when we are the
        ground station that restarted: that ACK can arrive in the middle of our next transfer
        (it is about the old upload, never an answer to ours), so the callers count it as busy
        too.
        """
        end_s = self._clock() + self.busy_retry_s
        while True:
            try:
                return transfer()
            except MissionRejected as exc:
                if exc.result not in busy or self._clock() >= end_s:
                    raise
                log.info("%s (vehicle busy?); retrying in %g s", exc, _RETRY_PAUSE_S)
                self._pause(_RETRY_PAUSE_S)

    def _pause(self, seconds: float) -> None:
        """Wait ``seconds`` while the link keeps being read (listeners, GCS heartbeat)."""
        end_s = self._clock() + seconds
        while (remaining_s := end_s - self._clock()) > 0:
            self.link.recv((), remaining_s)

    def download_mission(self) -> tuple[MissionItemInt, ...]:
        """The mission the autopilot holds, in its layout (ArduPilot: seq 0 = its home)."""
        held: tuple[MissionItemInt, ...] = self._while_busy(
            lambda: self._run(MissionDownload(target=self.autopilot, timeouts=self.timeouts)),
            busy=(MAV_MISSION_DENIED, MAV_MISSION_OPERATION_CANCELLED),
        )
        self.mission_count = len(held)
        return held

    def clear_mission(self) -> None:
        """MISSION_CLEAR_ALL."""
        self._run(MissionClear(target=self.autopilot, timeouts=self.timeouts))
        self.mission_count = 0

    def set_current(self, seq: int) -> None:
        """DO_SET_MISSION_CURRENT ``seq`` (in AUTO at the tour start a this starts a tour)."""
        self._run(MissionSetCurrent(seq, target=self.autopilot, timeouts=self.timeouts))

    # -- flying -------------------------------------------------------------------------------
    def _armed(self) -> bool:
        hb = self.last_heartbeat
        return hb is not None and bool(hb.base_mode & MAV_MODE_FLAG_SAFETY_ARMED)

    def _armed_in_auto(self) -> bool:
        hb = self.last_heartbeat
        return (
            self._armed()
            and hb is not None
            and hb.custom_mode == custom_mode(self.flavour, FlightMode.AUTO)
        )

    def on_ground(self, altitude_m: float) -> bool:
        """Disarmed, and the last GLOBAL_POSITION_INT is below ``ON_GROUND_ALT_M`` (or half
        the tour altitude ``altitude_m``, if lower) above home.

        False when no position has been seen (an aircraft of unknown height is treated as
        airborne, as before takeoff support existed).
        """
        pos = self.last_position
        below_m = min(ON_GROUND_ALT_M, 0.5 * altitude_m)
        return not self._armed() and pos is not None and pos.relative_alt < below_m * 1000.0

    def wait_prearm(self) -> bool:
        """Wait until the autopilot's pre-arm checks pass (SYS_STATUS bit 0x10000000).

        Returns True when they pass, False when the vehicle does not report them (no
        SYS_STATUS within 3 s, or the bit not present/enabled: arm and see). Raises
        ``LinkTimeout`` with the autopilot's last "PreArm: …" text after ``prearm_timeout_s``.
        ArduPlane 4.6 needs ≈ 23 s of simulated time after boot (GPS fix, EKF).
        """
        start_s = self._clock()
        end_s = start_s + self.prearm_timeout_s
        while True:
            st = self.last_sys_status
            if st is None and self._clock() - start_s >= _SYS_STATUS_WAIT_S:
                return False
            if st is not None:
                if not (
                    st.onboard_control_sensors_present
                    & st.onboard_control_sensors_enabled
                    & MAV_SYS_STATUS_PREARM_CHECK
                ):
                    return False
                if st.onboard_control_sensors_health & MAV_SYS_STATUS_PREARM_CHECK:
                    return True
            if self._clock() >= end_s:
                why = f"; last: {self.last_prearm_text!r}" if self.last_prearm_text else ""
                raise LinkTimeout(
                    f"arm: the autopilot's pre-arm checks did not pass within "
                    f"{self.prearm_timeout_s:g} s (SYS_STATUS pre-arm bit clear"
                    f"{why})"
                )
            self.link.recv((SysStatus,), min(_FOLLOW_POLL_S, end_s - self._clock()))

    def arm(self) -> None:
        """Arm once the pre-arm checks pass; a refusal (FAILED, TEMPORARILY_REJECTED) is
        retried once a second until ``prearm_timeout_s`` (checks can fail again briefly)."""
        if self._armed():
            return
        self.wait_prearm()
        end_s = self._clock() + self.prearm_timeout_s
        while True:
            try:
                self._run(commands.arm(target=self.autopilot, timeouts=self.timeouts))
                return
            except commands.CommandRejected as exc:
                retry = exc.result in (MAV_RESULT_FAILED, MAV_RESULT_TEMPORARILY_REJECTED)
                if not retry or self._clock() >= end_s:
                    why = f" ({self.last_prearm_text})" if self.last_prearm_text else ""
                    raise commands.CommandRejected(exc.command, exc.result, f"arm{why}") from exc
                self._pause(_RETRY_PAUSE_S)

    def take_off(self, altitude_m: float, timeout_s: float) -> bool:
        """From the ground: fly a NAV_TAKEOFF to ``altitude_m``; False (nothing done) if airborne.

        The takeoff mission is home + NAV_TAKEOFF (x = y = 0: from where it stands). ArduPlane
        climbs out, then ends the mission and circles home in RTL: the same state as after a
        tour, from which ``hold`` / ``start_tour`` go on. Done on MISSION_ITEM_REACHED of the
        takeoff, or when the armed aircraft leaves AUTO (mission end). Raises ``LinkTimeout``
        after ``timeout_s``.
        """
        end_s = self._clock() + _SYS_STATUS_WAIT_S
        while self.last_position is None and (left_s := end_s - self._clock()) > 0:
            self.link.recv((GlobalPositionInt,), min(_FOLLOW_POLL_S, left_s))  # a first fix
        if not self.on_ground(altitude_m):
            return False
        home = MissionItemInt(
            seq=0,
            frame=MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
            command=16,
            x=0,
            y=0,
            z=0.0,
            autocontinue=1,
        )
        takeoff = MissionItemInt(
            seq=1,
            frame=MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
            command=MAV_CMD_NAV_TAKEOFF,
            param1=TAKEOFF_PITCH_DEG,
            x=0,
            y=0,
            z=float(altitude_m),
            autocontinue=1,
        )
        sent = vehicle_items((home, takeoff), self.flavour)
        self._upload(sent)
        self.mission_count = len(sent)
        seq = first_tour_seq(self.flavour)
        log_start = len(self._flight_log or [])
        self._flight_log = self._flight_log or []
        self.set_current(seq)
        self._set_mode(FlightMode.AUTO)
        self.arm()
        end_s = self._clock() + timeout_s
        auto = custom_mode(self.flavour, FlightMode.AUTO)
        while True:
            for msg in self._flight_log[log_start:]:
                if isinstance(msg, MissionItemReached) and msg.seq == seq:
                    self._flight_log = None
                    return True
            log_start = len(self._flight_log)
            hb = self.last_heartbeat
            if self._armed() and hb is not None and hb.custom_mode != auto:
                self._flight_log = None
                return True  # mission end: ArduPlane switched itself to RTL
            if self._clock() >= end_s:
                self._flight_log = None
                raise LinkTimeout(f"takeoff: not done within {timeout_s:g} s")
            self.link.recv(
                (MissionItemReached, Heartbeat), min(_FOLLOW_POLL_S, end_s - self._clock())
            )

    def _set_mode(self, mode: FlightMode) -> None:
        self._run(
            commands.set_flight_mode(
                mode, self.flavour, target=self.autopilot, timeouts=self.timeouts
            )
        )

    def hold(self) -> None:
        """Mode LOITER (PX4: AUTO.LOITER), before the next tour's mission goes up.

        An aircraft left armed in AUTO after a tour must not fly a newly uploaded mission's
        items before the read-back has verified them; in LOITER it circles until
        ``start_tour`` puts it back in AUTO at the tour start.
        """
        self._set_mode(FlightMode.LOITER)
        # The last HEARTBEAT (up to 1 s old) still says AUTO: it no longer tells how to start.
        self.last_heartbeat = None

    def start_tour(self) -> str:
        """Start the uploaded tour; returns how (``mission_start`` or ``auto_arm``).

        Armed in AUTO already (after a previous tour): MISSION_START. Otherwise: set the
        current item to the tour start a (seq 1, PX4: 0), then mode AUTO (PX4: AUTO.MISSION)
        and arm, so the aircraft enters AUTO armed at a.
        """
        self._flight_log = []
        if self._armed_in_auto():
            self._run(commands.mission_start(target=self.autopilot, timeouts=self.timeouts))
            return "mission_start"
        self.set_current(first_tour_seq(self.flavour))
        self._set_mode(FlightMode.AUTO)
        self.arm()
        return "auto_arm"

    def follow_tour(
        self,
        timeout_s: float,
        on_event: Callable[[Message], None] | None = None,
        *,
        tour_id: int | None = None,
        nonce: int | None = None,
    ) -> TourProgress:
        """Watch the tour until its last item is reached.

        Ends on MISSION_ITEM_REACHED(last), on MISSION_CURRENT(last, COMPLETE) after the tour
        was seen in progress, or on a FERRY_TOUR_SUMMARY of ``tour_id`` (and ``nonce``) once
        the tour was seen in progress and heading for its last item; events since
        ``start_tour`` count, also those that came in during the start commands. Raises
        ``LinkTimeout`` after ``timeout_s`` (the watchdog) and ``LinkError`` when the
        autopilot's HEARTBEAT stops for ``heartbeat_loss_s``.
        """
        if not self.mission_count or self.mission_count < 3:
            raise ValueError("follow_tour needs an uploaded (or downloaded) tour mission")
        if self._flight_log is None:
            self._flight_log = []
        watch = _TourWatch(
            last=self.mission_count - 1, tour_id=tour_id, on_event=on_event, nonce=nonce
        )
        start_s = self._clock()
        seen = 0
        while True:
            for msg in self._flight_log[seen:]:
                seen += 1
                ended_by = watch.see(msg, self.radio)
                if ended_by:
                    return TourProgress(
                        reached=tuple(watch.reached),
                        last_seq=watch.last,
                        ended_by=ended_by,
                        duration_s=self._clock() - start_s,
                    )
            elapsed_s = self._clock() - start_s
            if elapsed_s >= timeout_s:
                raise LinkTimeout(
                    f"tour: item {watch.last} not reached within {timeout_s:g} s "
                    f"(current item {watch.current})"
                )
            if elapsed_s > self.heartbeat_loss_s and not self.link.vehicle_alive(
                self.heartbeat_loss_s, self.autopilot
            ):
                raise LinkError(
                    f"tour: no HEARTBEAT from autopilot for {self.heartbeat_loss_s:g} "
                    f"s (current item {watch.current})"
                )
            # The listener logs what arrives; recv only pumps the link (and the heartbeat).
            self.link.recv(
                (MissionCurrent, MissionItemReached, FerryTourSummary),
                min(_FOLLOW_POLL_S, timeout_s - elapsed_s),
            )

    def fetch_report(self, tour_id: int, *, nonce: int | None = None) -> TourReport:
        """Assemble and acknowledge the report of ``tour_id``; request it if not all in yet.

        ``nonce``: the attempt's (radio params NONCE_HI/NONCE_LO); records carrying another
        are not assembled. Records that came in before this link saw the tour flown (in
        progress, then its last item) are dropped: a report cannot precede its flight.
        """
        machine = TourReportCollect(tour_id, nonce=nonce, target=self.radio, timeouts=self.timeouts)
        if self._flight_log is not None:
            # The records the radio sent at the tour's end may still sit in the socket.
            self.link.drain()
        logged, self._flight_log = self._flight_log or [], None
        early = _before_flown(logged, self.mission_count)
        refused = sum(
            1
            for m in logged[:early]
            if isinstance(m, FerryTourSummary | FerryTourNode)
            and m.tour_id == tour_id
            and getattr(m, "node_count", 1) > 0
        )
        if refused:
            log.warning(
                "tour %d: %d of its report records came before the tour was seen flown: refused",
                tour_id,
                refused,
            )
        ack: list[Message] = []
        for msg in logged[early:]:
            if isinstance(msg, FerryTourSummary | FerryTourNode) and not machine.done:
                ack += machine.on_message(msg)
        if machine.done:
            # The radio sent the whole report at the tour's end: only the ACK is left to send.
            self.link.send_all(ack)
            report = machine.result
        else:
            report = self._run(machine)
        self._acked_tours.add(tour_id)
        return report


def _before_flown(logged: Sequence[Message], mission_count: int | None) -> int:
    """How many leading entries of a flight log precede the end of the tour (0: none to drop).

    Only a log holding the autopilot's events can tell; the end is where ``_TourWatch``
    would have ended ``follow_tour`` on items alone. A log without that end drops every
    report record in it that precedes the autopilot's last event.
    """
    if not mission_count or mission_count < 3:
        return 0
    watch = _TourWatch(last=mission_count - 1, tour_id=None, on_event=None)
    radio = Target(system=-1, component=-1)  # items only: no report may end the watch
    last_event = 0
    for i, msg in enumerate(logged):
        if isinstance(msg, MissionCurrent | MissionItemReached):
            last_event = i + 1
            if watch.see(msg, radio):
                return i + 1
    return last_event


class _TourWatch:
    """The end-of-tour rule of ``follow_tour``, fed one logged event at a time."""

    def __init__(
        self,
        *,
        last: int,
        tour_id: int | None,
        on_event: Callable[[Message], None] | None,
        nonce: int | None = None,
    ) -> None:
        self.last = last
        self.tour_id = tour_id
        self.nonce = nonce
        self.on_event = on_event
        self.reached: list[int] = []
        self.current = -1
        self._seen_active = False

    def see(self, msg: Message, radio: Target) -> str:
        """How the tour ended (``tour_report``, ``item_reached``, ``mission_complete``) or ''."""
        if isinstance(msg, FerryTourSummary):
            # The radio's word ends the tour only once the aircraft was seen in progress and
            # heading for c (its ITEM_REACHED lost): a report cannot come before its flight.
            done = (
                from_target(msg, radio)
                and self.tour_id is not None
                and msg.tour_id == self.tour_id
                and msg.node_count > 0
                and (self.nonce is None or msg.nonce == self.nonce)
                and self._seen_active
                and self.current == self.last
            )
            return "tour_report" if done else ""
        if not isinstance(msg, MissionCurrent | MissionItemReached):
            return ""
        if self.on_event is not None:
            self.on_event(msg)
        if isinstance(msg, MissionItemReached):
            self.reached.append(msg.seq)
            return "item_reached" if msg.seq == self.last else ""
        self.current = msg.seq
        self._seen_active = self._seen_active or msg.seq < self.last
        complete = msg.seq == self.last and msg.mission_state == MISSION_STATE_COMPLETE
        return "mission_complete" if self._seen_active and complete else ""
