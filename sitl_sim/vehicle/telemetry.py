"""Periodic streams of the simulated vehicle: heartbeats, position, attitude, status, home.

Rates are wall-clock (a GCS sees the same rates at any speed-up); SET_MESSAGE_INTERVAL changes
them. Every component sends its HEARTBEAT at 1 Hz.
"""

from __future__ import annotations

import math

from sitl_sim.vehicle.autopilot import Autopilot
from sitl_sim.vehicle.outgoing import Outgoing

__all__ = ["DEFAULT_INTERVALS_S", "Streams", "boot_ms_of", "component_heartbeat"]

HEARTBEAT, SYS_STATUS, ATTITUDE, GPI, MISSION_CURRENT, HOME, VERSION = 0, 1, 30, 33, 42, 242, 148
DEFAULT_INTERVALS_S = {
    HEARTBEAT: 1.0,
    SYS_STATUS: 1.0,
    ATTITUDE: 0.25,
    GPI: 0.25,
    MISSION_CURRENT: 1.0,
    HOME: 5.0,
}


def component_heartbeat(component: int) -> Outgoing:
    """HEARTBEAT of a radio or node: ONBOARD_CONTROLLER (18), autopilot INVALID (8), active."""
    return Outgoing(
        name="heartbeat",
        component=component,
        fields={
            "type": 18,
            "autopilot": 8,
            "base_mode": 0,
            "custom_mode": 0,
            "system_status": 4,
            "mavlink_version": 3,
        },
    )


class Streams:
    """Which autopilot message is due when (wall clock), and how to build each."""

    def __init__(self, ap: Autopilot, *, components: list[int], t0_s: float) -> None:
        self._ap = ap
        self._components = components
        self._t0_s = t0_s
        self._next_s = {msg_id: t0_s for msg_id in DEFAULT_INTERVALS_S}
        self._next_sim_s = 0.0
        ap.message_by_id = self.message

    def due(self, now_s: float) -> list[Outgoing]:
        """Every stream message whose time has come."""
        out: list[Outgoing] = []
        for msg_id, default_s in DEFAULT_INTERVALS_S.items():
            interval_s = self._interval_s(msg_id, default_s)
            if interval_s is None or now_s < self._next_s[msg_id]:
                continue
            self._next_s[msg_id] = now_s + interval_s
            out += self.message(msg_id, now_s=now_s)
            if msg_id == HEARTBEAT:
                out += [component_heartbeat(c) for c in self._components]
        return out

    def due_sim(self) -> list[Outgoing]:
        """GLOBAL_POSITION_INT paced by SIMULATED time, for lock-step (``--speedup max``) flight.

        Wall-clock pacing gives a GCS only a handful of fixes of a tour that flies in 0.1 s; at
        the requested interval in simulated seconds it sees the whole track (as ArduPilot's SITL
        scales its streams with its speed-up).
        """
        sim_s = self._ap.time_s
        interval_s = self._interval_s(GPI, DEFAULT_INTERVALS_S[GPI])
        if interval_s is None or sim_s < self._next_sim_s:
            return []
        self._next_sim_s = sim_s + interval_s
        return self.message(GPI)

    def _interval_s(self, msg_id: int, default_s: float) -> float | None:
        req_us = self._ap.intervals_us.get(msg_id, 0.0)
        if req_us == -1.0:
            return None
        return default_s if req_us <= 0.0 else req_us * 1e-6

    def message(self, msg_id: int, *, now_s: float | None = None) -> list[Outgoing]:
        """The message with MAVLink id ``msg_id`` now, or [] if we do not send it."""
        ap = self._ap
        boot_ms = boot_ms_of(ap.time_s)
        if msg_id == HEARTBEAT:
            return [ap.heartbeat()]
        if msg_id == MISSION_CURRENT:
            return [ap.mission_current()]
        if msg_id == GPI:
            return [self._position(boot_ms)]
        if msg_id == ATTITUDE:
            p = ap.pose
            return [
                Outgoing(
                    name="attitude",
                    fields={
                        "time_boot_ms": boot_ms,
                        "roll": p.roll_rad,
                        "pitch": 0.0,
                        "yaw": _wrap(p.heading_rad),
                        "rollspeed": 0.0,
                        "pitchspeed": 0.0,
                        "yawspeed": p.turn_rate_rps,
                    },
                )
            ]
        if msg_id == SYS_STATUS:
            sensors = 0x0020 | 0x0008  # GPS + differential pressure: enough to look healthy
            fence_ok = 0x100000  # GEOFENCE healthy (not breached), as ArduPilot with no fence
            prearm = 0x10000000  # MAV_SYS_STATUS_PREARM_CHECK: healthy once armable (ArduPilot)
            ready = prearm if (ap.prearm_ok or ap.armed) else 0
            return [
                Outgoing(
                    name="sys_status",
                    fields={
                        "onboard_control_sensors_present": sensors | prearm,
                        "onboard_control_sensors_enabled": sensors | prearm,
                        "onboard_control_sensors_health": sensors | fence_ok | ready,
                        "load": 100,
                        "voltage_battery": 12600,
                        "current_battery": -1,
                        "battery_remaining": 100,
                        "drop_rate_comm": 0,
                        "errors_comm": 0,
                        "errors_count1": 0,
                        "errors_count2": 0,
                        "errors_count3": 0,
                        "errors_count4": 0,
                    },
                )
            ]
        if msg_id == HOME:
            o = ap.origin
            return [
                Outgoing(
                    name="home_position",
                    fields={
                        "latitude": o.lat_e7,
                        "longitude": o.lon_e7,
                        "altitude": int(o.alt_m * 1000),
                        "x": 0.0,
                        "y": 0.0,
                        "z": 0.0,
                        "q": [1.0, 0.0, 0.0, 0.0],
                        "approach_x": 0.0,
                        "approach_y": 0.0,
                        "approach_z": 0.0,
                    },
                )
            ]
        if msg_id == VERSION:
            return [_version()]
        return []

    def _position(self, boot_ms: int) -> Outgoing:
        ap = self._ap
        p = ap.pose
        lat_e7, lon_e7 = ap.origin.to_e7(p.x_m, p.y_m)
        alt_m = ap.relative_alt_m
        vx = int(round(100 * p.speed_mps * math.cos(p.heading_rad)))  # north [cm/s]
        vy = int(round(100 * p.speed_mps * math.sin(p.heading_rad)))  # east [cm/s]
        hdg_cdeg = int(round(math.degrees(p.heading_rad) * 100)) % 36000
        return Outgoing(
            name="global_position_int",
            fields={
                "time_boot_ms": boot_ms,
                "lat": lat_e7,
                "lon": lon_e7,
                "alt": int(round((ap.origin.alt_m + alt_m) * 1000)),
                "relative_alt": int(round(alt_m * 1000)),
                "vx": vx,
                "vy": vy,
                "vz": 0,
                "hdg": hdg_cdeg,
            },
        )


def boot_ms_of(time_s: float) -> int:
    """time_boot_ms of a simulated time: rounded, so k·Δt lands on its millisecond."""
    return int(round(1000.0 * time_s)) & 0xFFFFFFFF


def _wrap(angle_rad: float) -> float:
    return (angle_rad + math.pi) % (2.0 * math.pi) - math.pi


def _version() -> Outgoing:
    # MISSION_INT | PARAM_FLOAT | COMMAND_INT | MAVLINK2 | MISSION_FLOAT, as ArduPilot advertises.
    caps = 4 | 2 | 8 | 1 | 8192
    return Outgoing(
        name="autopilot_version",
        fields={
            "capabilities": caps,
            "flight_sw_version": 0x04050000,
            "middleware_sw_version": 0,
            "os_sw_version": 0,
            "board_version": 0,
            "flight_custom_version": [0] * 8,
            "middleware_custom_version": [0] * 8,
            "os_custom_version": [0] * 8,
            "vendor_id": 0,
            "product_id": 0,
            "uid": 1,
        },
    )
