"""``MavLink``: the socket, the tlog, signing, the GCS heartbeat and the sans-I/O driver.

Wraps ``mavutil.mavlink_connection(url, dialect="ferry")``; the URL is exactly what mavutil
takes (``udpin:127.0.0.1:14550``, ``udpout:HOST:PORT``, ``tcp:HOST:PORT``, ``/dev/ttyUSB0`` ...).
Everything sent and received goes to the optional tlog as ``>Q`` µs since 1970 + the raw packet
(the tlog layout of MAVProxy and QGroundControl); like MAVProxy, sent records carry 3 in the
timestamp's low two bits.

``forward=URL`` relays the link to a second connection for a live view (QGroundControl,
MAVProxy): every packet received from the vehicle is written there unchanged, and the packets
that peer sends are written to the vehicle unchanged (logged as sent), unless
``forward_read_only``, when they are read and dropped. The peer is untrusted: nothing it sends
reaches ferry's own protocol machines, only the vehicle.
"""

from __future__ import annotations

import logging
import math
import struct
import time
from collections.abc import Callable, Iterable
from pathlib import Path
from types import TracebackType
from typing import Any, BinaryIO, TypeVar

import ferry_dialect
from ferry_dialect.connection import connection_problem
from ferry_gcs.errors import ConfigError, LinkTimeout
from ferry_gcs.mavlink.convert import from_pymavlink, to_pymavlink
from ferry_gcs.mavlink.machine import Machine
from ferry_gcs.mavlink.messages import Heartbeat, Message, Target

__all__ = ["DEFAULT_BAUD", "MavLink", "read_signing_key"]

log = logging.getLogger(__name__)
R = TypeVar("R")

MAV_TYPE_GCS = 6
MAV_AUTOPILOT_INVALID = 8
MAV_STATE_ACTIVE = 4
_POLL_S = 0.05
"""Longest single wait on the socket, so the heartbeat and deadlines stay on time [s]."""
_SIGNING_KEY_HEX_CHARS = 64
DEFAULT_BAUD = 57600
"""Serial line rate [bit/s] for ``/dev/tty*`` URLs: the telemetry radios' rate (SiK/3DR ship at
57600). pymavlink's own default, 115200, suits USB to a flight controller; pass ``baud``."""
AUTOPILOT = Target(system=1, component=1)
"""The vehicle whose HEARTBEAT ``vehicle_alive`` watches by default (wire contract)."""


def read_signing_key(path: str | Path) -> bytes:
    """The 32-byte MAVLink 2 signing key in ``path`` (64 hex characters, whitespace ignored).

    Raises ``ConfigError("PATH: signing key: ...")`` for a missing file or a malformed key.
    """
    try:
        text = Path(path).read_text(encoding="ascii", errors="replace").strip()
    except OSError as exc:
        raise ConfigError(f"{path}: signing key: cannot read ({exc.strerror})") from None
    if len(text) != _SIGNING_KEY_HEX_CHARS:
        raise ConfigError(
            f"{path}: signing key: expected 64 hex characters (32 bytes), "
            f"got {len(text)} characters"
        )
    try:
        return bytes.fromhex(text)
    except ValueError:
        raise ConfigError(f"{path}: signing key: not hexadecimal") from None


class MavLink:
    """A MAVLink 2 connection of the ground station (system 255, component 190)."""

    def __init__(
        self,
        url: str,
        *,
        source_system: int = 255,
        source_component: int = 190,
        signing_key: bytes | None = None,
        tlog_path: str | Path | None = None,
        clock: Callable[[], float] = time.monotonic,
        wall_clock: Callable[[], float] = time.time,
        heartbeat_period_s: float = 1.0,
        vehicle: Target = AUTOPILOT,
        baud: int = DEFAULT_BAUD,
        forward: str | None = None,
        forward_read_only: bool = False,
    ) -> None:
        from pymavlink import mavutil

        ferry_dialect.install()
        self.url = url
        self.us = Target(system=source_system, component=source_component)
        self.vehicle = vehicle
        self._clock = clock
        self._wall_clock = wall_clock
        self._heartbeat_period_s = heartbeat_period_s
        self._next_heartbeat_s = clock()
        self._last_heartbeat_s: dict[tuple[int, int], float] = {}
        self._listeners: list[Callable[[Message], None]] = []
        self._tlog: BinaryIO | None = open(tlog_path, "wb") if tlog_path else None
        problem = connection_problem(url)
        if problem is not None:
            raise ConfigError(f"connection {problem}")
        try:
            self._conn: Any = mavutil.mavlink_connection(
                url,
                dialect=ferry_dialect.DIALECT,
                source_system=source_system,
                source_component=source_component,
                baud=baud,
            )
        except (OSError, ValueError) as exc:  # serial.SerialException is an OSError
            raise ConfigError(f"connection {url!r}: cannot open it: {exc}") from None
        self._conn.mav.set_send_callback(self._log_sent)
        if signing_key is not None:
            self.setup_signing(signing_key)
        self._forward: Any = None
        self._forward_read_only = forward_read_only
        self.forwarded = [0, 0]
        """Packets relayed [vehicle -> forward peer, forward peer -> vehicle]."""
        if forward is not None:
            try:
                self._forward = mavutil.mavlink_connection(
                    forward,
                    dialect=ferry_dialect.DIALECT,
                    source_system=source_system,
                    source_component=source_component,
                    baud=baud,
                )
            except (OSError, ValueError) as exc:
                self.close()
                raise ConfigError(f"--forward: {forward}: cannot open: {exc}") from None

    @property
    def local_address(self) -> tuple[str, int] | None:
        """The bound (host, port) of a UDP/TCP link, e.g. after ``udpin:127.0.0.1:0``."""
        port = getattr(self._conn, "port", None)
        getsockname = getattr(port, "getsockname", None)
        return None if getsockname is None else tuple(getsockname()[:2])

    # -- signing, tlog ------------------------------------------------------------------------
    def setup_signing(self, key: bytes, sign_outgoing: bool = True) -> None:
        """Sign with ``key`` (32 bytes) and refuse unsigned incoming packets."""
        if len(key) != 32:
            raise ValueError(f"a MAVLink signing key is 32 bytes, got {len(key)}")
        # No allow_unsigned_callback: pymavlink then turns every unsigned packet into BAD_DATA.
        self._conn.setup_signing(key, sign_outgoing=sign_outgoing)

    def _log(self, packet: bytes, low_bits: int) -> None:
        if self._tlog is None:
            return
        usec = (int(self._wall_clock() * 1e6) & ~3) | low_bits
        self._tlog.write(struct.pack(">Q", usec) + packet)

    def _log_sent(self, msg: Any) -> None:
        self._log(bytes(msg.get_msgbuf()), 3)

    # -- sending ------------------------------------------------------------------------------
    def send(self, msg: Message) -> None:
        """Encode and send one record."""
        log.debug("send %s", msg)
        self._conn.mav.send(to_pymavlink(self._conn.mav, msg))

    def send_all(self, msgs: Iterable[Message]) -> None:
        """Send each record in order."""
        for msg in msgs:
            self.send(msg)

    def _relay_from_peer(self, limit: int = 32) -> None:
        # Bounded per call, so a flooding peer cannot starve the vehicle link.
        for _ in range(limit):
            raw = self._forward.recv_msg()
            if raw is None:
                return
            if raw.get_type() == "BAD_DATA" or self._forward_read_only:
                continue
            packet = bytes(raw.get_msgbuf())
            self._conn.write(packet)
            self._log(packet, 3)
            self.forwarded[1] += 1

    def _tick(self) -> None:
        if self._forward is not None:
            self._relay_from_peer()
        now = self._clock()
        if now < self._next_heartbeat_s:
            return
        self._next_heartbeat_s = now + self._heartbeat_period_s
        self.send(
            Heartbeat(
                type=MAV_TYPE_GCS, autopilot=MAV_AUTOPILOT_INVALID, system_status=MAV_STATE_ACTIVE
            )
        )
        if self._tlog is not None:
            self._tlog.flush()

    # -- receiving ----------------------------------------------------------------------------
    def add_listener(self, listener: Callable[[Message], None]) -> None:
        """Call ``listener(record)`` for every record received, whatever ``recv`` waits for."""
        self._listeners.append(listener)

    def _poll(self) -> tuple[bool, Message | None]:
        """(a packet arrived, its record or None when the GCS keeps no record of its type)."""
        raw = self._conn.recv_msg()
        if raw is None:
            return False, None
        if raw.get_type() == "BAD_DATA":
            log.debug("dropped bad/unsigned data from %s", self.url)
            return True, None
        packet = bytes(raw.get_msgbuf())
        self._log(packet, 0)
        if self._forward is not None:
            try:
                self._forward.write(packet)
                self.forwarded[0] += 1
            except OSError as exc:  # nobody listening yet (ICMP refused): the view waits
                log.debug("forward: %s", exc)
        msg = from_pymavlink(raw)
        if msg is None:
            return True, None
        if isinstance(msg, Heartbeat):
            self._last_heartbeat_s[(msg.src_system, msg.src_component)] = self._clock()
        for listener in self._listeners:
            listener(msg)
        return True, msg

    def recv(self, types: Iterable[type[Message]] | None, timeout_s: float) -> Message | None:
        """The next record of one of ``types`` (any when None) within ``timeout_s``, or None.

        Keeps the GCS heartbeat going while it waits; other records go to the listeners only.
        """
        wanted = None if types is None else tuple(types)
        deadline_s = self._clock() + max(timeout_s, 0.0)
        while True:
            self._tick()
            arrived, msg = self._poll()
            if msg is not None and (wanted is None or isinstance(msg, wanted)):
                return msg
            remaining_s = deadline_s - self._clock()
            if remaining_s <= 0:
                return None
            if not arrived:
                # Only sleep when the socket (and pymavlink's parse buffer) is drained.
                self._conn.select(min(remaining_s, _POLL_S))

    def drain(self, limit: int = 64) -> int:
        """Read the packets already buffered, without waiting (the listeners see each one).

        Returns how many were read; stops after ``limit`` so a flood cannot hold the caller.
        """
        for n in range(limit):
            arrived, _ = self._poll()
            if not arrived:
                return n
        return limit

    def vehicle_alive(self, within_s: float = 3.0, who: Target | None = None) -> bool:
        """True when ``who`` (default: the autopilot) sent a HEARTBEAT within ``within_s``."""
        who = who or self.vehicle
        seen_s = self._last_heartbeat_s.get((who.system, who.component))
        return seen_s is not None and self._clock() - seen_s <= within_s

    # -- the driver of the sans-I/O machines --------------------------------------------------
    def run(self, machine: Machine[R], *, timeout_s: float | None = None) -> R:
        """Drive ``machine`` to completion; ``timeout_s`` bounds the whole transaction."""
        self.send_all(machine.start())
        end_s = math.inf if timeout_s is None else self._clock() + timeout_s
        wait_until_s = self._clock() + machine.timeout_s
        while not machine.done:
            if self._clock() >= end_s:
                raise LinkTimeout(
                    f"{machine.what}: not finished within {timeout_s:g} s", step=machine.what
                )
            msg = self.recv(machine.accepts, min(wait_until_s, end_s) - self._clock())
            if msg is None:
                if self._clock() < wait_until_s:
                    continue
                out = machine.on_timeout()
                log.log(
                    logging.WARNING if machine.warn_on_timeout else logging.DEBUG,
                    "%s: timeout, retry %d",
                    machine.what,
                    machine.retries,
                )
            else:
                before = machine.progress
                out = machine.on_message(msg)
                if machine.progress == before:
                    self.send_all(out)
                    continue
            wait_until_s = self._clock() + machine.timeout_s
            self.send_all(out)
        return machine.result

    # -- lifetime -----------------------------------------------------------------------------
    def close(self) -> None:
        """Close the connection, the forward and the tlog."""
        if getattr(self, "_forward", None) is not None:
            self._forward.close()
            self._forward = None
        self._conn.close()
        if self._tlog is not None:
            self._tlog.close()
            self._tlog = None

    def __enter__(self) -> MavLink:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()
