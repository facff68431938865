"""A small scripted pymavlink vehicle for the loopback tests (not the SITL).

One UDP socket (``udpout`` to the GCS), three components on it like the contract: autopilot
1/1, sensor node 1/25 (params P_TARGET/RT_DB/SIGMA/PHI, range-checked) and ferry radio 1/191
(TOUR_ID, D_MAX_M). Mission server (seq 0 replaced by its own home on download, ArduPilot
style), commands, and a "tour": once armed in AUTO it emits MISSION_CURRENT and
MISSION_ITEM_REACHED for seq 1..last every 20 ms, then the tour is finished for the radio.
Its loop is bounded by ``lifetime_s``; ``stop()`` joins it.
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass, field

import ferry_dialect

ferry_dialect.install()
from pymavlink import mavutil  # noqa: E402
from pymavlink.dialects.v20 import ferry  # noqa: E402

NODE_RANGES = {
    "P_TARGET": (0.0, 1.0),
    "RT_DB": (-40.0, 40.0),
    "SIGMA": (0.0, 1.0),
    "PHI": (0.01, 100.0),
}
HOME_E7 = (-274000000, 1530000000)


@dataclass
class Seen:
    param_sets: list[tuple[int, str, float]] = field(default_factory=list)
    report_acks: list[int] = field(default_factory=list)
    commands: list[int] = field(default_factory=list)
    mission_counts: int = 0


class LoopbackVehicle(threading.Thread):
    def __init__(
        self,
        gcs_port: int | None,
        *,
        key: bytes | None = None,
        lifetime_s: float = 300.0,
        heartbeat_until_arm_only: bool = False,
        flies: bool = True,
    ) -> None:
        super().__init__(daemon=True)
        # gcs_port None: listen on a free port (``port``) and answer whoever speaks first.
        url = "udpin:127.0.0.1:0" if gcs_port is None else f"udpout:127.0.0.1:{gcs_port}"
        self.conn = mavutil.mavlink_connection(
            url, source_system=1, source_component=1, dialect="ferry"
        )
        self.port = self.conn.port.getsockname()[1]
        self.node = ferry.MAVLink(self.conn, srcSystem=1, srcComponent=25)
        self.radio = ferry.MAVLink(self.conn, srcSystem=1, srcComponent=191)
        if key is not None:
            self.conn.setup_signing(key, sign_outgoing=True)
            self.node.signing = self.radio.signing = self.conn.mav.signing
        self.lifetime_s = lifetime_s
        self.silent_after_arm = heartbeat_until_arm_only
        self.flies = flies
        """False: arming in AUTO schedules no tour (decided here, before the thread runs: a test
        that emptied ``tour_steps`` after ``start_tour`` raced the thread, which schedules the
        tour just after sending the command's ACK)."""
        self.stored: list = []
        self.incoming: list | None = None
        self.count = 0
        self.node_params = {"P_TARGET": 1.0, "RT_DB": -30.0, "SIGMA": 0.2, "PHI": 1.0}
        self.radio_params = {"TOUR_ID": 0.0, "D_MAX_M": 0.0}
        self.armed, self.mode, self.current = False, 0, 0
        self.tour_steps: list[int] = []
        self.finished_tours: set[int] = set()
        self.seen = Seen()
        self.ignore_item_once: set[int] = set()
        """Upload items to ignore the first time (as if lost): the GCS must time out and resend."""
        self.final_acks_lost = 0
        """Accepted uploads whose final ACK is lost (not sent): the GCS re-sends the last item."""
        self.forget_upload_at_last_item = 0
        """Uploads dropped (not stored, no ACK) when their last item arrives, as if the vehicle's
        upload timeout had just ended them."""
        self._halt = threading.Event()

    def stop(self) -> None:
        self._halt.set()
        self.join(timeout=5.0)
        self.conn.close()

    def run(self) -> None:
        end_s = time.monotonic() + self.lifetime_s
        next_hb_s = next_step_s = 0.0
        while not self._halt.is_set() and time.monotonic() < end_s:
            now = time.monotonic()
            if now >= next_hb_s and not (self.silent_after_arm and self.armed):
                self._heartbeats()
                next_hb_s = now + 0.2
            if self.tour_steps and now >= next_step_s:
                self._tour_step()
                next_step_s = now + 0.02
            m = self.conn.recv_match(blocking=True, timeout=0.01)
            if m is not None and m.get_type() != "BAD_DATA":
                self._handle(m)

    def _heartbeats(self) -> None:
        base = 1 | (128 if self.armed else 0)
        self.conn.mav.heartbeat_send(1, 3, base, self.mode, 4)
        self.node.heartbeat_send(18, 8, 0, 0, 4)
        self.radio.heartbeat_send(18, 8, 0, 0, 4)

    def _tour_step(self) -> None:
        seq = self.tour_steps.pop(0)
        self.conn.mav.mission_current_send(seq, len(self.stored) - 1, 3, 1)
        self.conn.mav.mission_item_reached_send(seq)
        if not self.tour_steps:
            self.finished_tours.add(int(self.radio_params["TOUR_ID"]))

    def _handle(self, m) -> None:
        kind = m.get_type()
        handler = getattr(self, f"_on_{kind.lower()}", None)
        if handler is not None and m.get_srcSystem() == 255:
            handler(m)

    # mission server
    def _on_mission_count(self, m) -> None:
        self.seen.mission_counts += 1
        self.incoming, self.count = [], m.count
        self._next_or_ack()

    def _on_mission_item_int(self, m) -> None:
        if self.incoming is None:
            # As ArduPlane 4.6 (GCS_Common.cpp handle_mission_item): not receiving, so ERROR.
            self.conn.mav.mission_ack_send(255, 190, 1)
            return
        if m.seq != len(self.incoming):
            return
        if m.seq == self.count - 1 and self.forget_upload_at_last_item > 0:
            self.forget_upload_at_last_item -= 1
            self.incoming = None
            return
        if m.seq in self.ignore_item_once:
            self.ignore_item_once.discard(m.seq)
            return
        self.incoming.append(m)
        self._next_or_ack()

    def _next_or_ack(self) -> None:
        if len(self.incoming) < self.count:
            self.conn.mav.mission_request_int_send(255, 190, len(self.incoming))
            return
        self.stored, self.incoming = self.incoming, None
        if self.final_acks_lost > 0:
            self.final_acks_lost -= 1
            return
        self.conn.mav.mission_ack_send(255, 190, 0)

    def _on_mission_request_list(self, m) -> None:
        self.conn.mav.mission_count_send(255, 190, len(self.stored))

    def _on_mission_request_int(self, m) -> None:
        it = self.stored[m.seq]
        x, y, frame = (HOME_E7[0], HOME_E7[1], 0) if m.seq == 0 else (it.x, it.y, it.frame)
        self.conn.mav.mission_item_int_send(
            255,
            190,
            m.seq,
            frame,
            it.command,
            0,
            it.autocontinue,
            it.param1,
            it.param2,
            it.param3,
            it.param4,
            x,
            y,
            it.z,
        )

    def _on_mission_clear_all(self, m) -> None:
        self.stored = []
        self.conn.mav.mission_ack_send(255, 190, 0)

    # params
    def _on_param_set(self, m) -> None:
        self.seen.param_sets.append((m.target_component, m.param_id, m.param_value))
        if m.target_component == 25 and m.param_id in self.node_params:
            lo, hi = NODE_RANGES[m.param_id]
            if lo <= m.param_value <= hi:  # out of range: echo the OLD value
                self.node_params[m.param_id] = m.param_value
            names = list(self.node_params)
            self.node.param_value_send(
                m.param_id.encode(),
                self.node_params[m.param_id],
                9,
                len(names),
                names.index(m.param_id),
            )
        elif m.target_component == 191 and m.param_id in self.radio_params:
            self.radio_params[m.param_id] = m.param_value
            names = list(self.radio_params)
            self.radio.param_value_send(
                m.param_id.encode(), m.param_value, 9, len(names), names.index(m.param_id)
            )

    # commands
    def _on_command_long(self, m) -> None:
        self.seen.commands.append(m.command)
        if m.command == 224:
            self.current = int(m.param1)
        elif m.command == 176:
            self.mode = int(m.param2)
        elif m.command == 400:
            self.armed = m.param1 == 1
        self.conn.mav.command_ack_send(m.command, 0, 0, 0, 255, 190)
        if self.flies and self.armed and self.mode == 10 and m.command in (176, 400, 300):
            self.tour_steps = list(range(1, len(self.stored)))

    # tour report
    def _on_ferry_tour_report_request(self, m) -> None:
        if m.tour_id not in self.finished_tours:
            self.radio.ferry_tour_summary_send(255, 190, m.tour_id, 0.0, 0.0, -1.0, 0, 0)
            return
        self.radio.ferry_tour_summary_send(
            255, 190, m.tour_id, 61.5, 61.5, self.radio_params["D_MAX_M"] or -1.0, 4 | 1, 1
        )
        self.radio.ferry_tour_node_send(
            255, 190, m.tour_id, 0, 1, 25, 4712.5, 20.0, 20.0, -0.75, 0.125
        )

    def _on_ferry_tour_report_ack(self, m) -> None:
        self.seen.report_acks.append(m.tour_id)
