"""The SITL's one MAVLink connection: every component on it, seeded loss, optional signing.

All components (autopilot 1, ferry radio 191, nodes 25+j) share one pymavlink connection, each
with its own encoder (own sequence numbers) writing through a lossy writer. Signing state is
shared by the encoders, so every outgoing packet is signed and unsigned incoming packets are
refused (pymavlink hands them up as BAD_DATA, which we drop).
"""

from __future__ import annotations

import logging
from collections.abc import Iterable
from typing import Any

import numpy as np

import ferry_dialect

ferry_dialect.install()

from pymavlink import mavutil  # noqa: E402  (MAVLINK20 must be set by ferry_dialect first)
from pymavlink.dialects.v20 import ferry  # noqa: E402

from ferry_dialect.connection import connection_problem  # noqa: E402
from sitl_sim import SimInputError  # noqa: E402
from sitl_sim.vehicle.outgoing import Outgoing  # noqa: E402

__all__ = ["Link", "read_signing_key"]

log = logging.getLogger(__name__)

SYSTEM_ID = 1
DEFAULT_BAUD = 57600
"""Serial links only: the usual telemetry-radio rate (SiK/3DR radios ship at 57600;
pymavlink's own default, 115200, is a USB/companion rate)."""
_MAX_DRAIN = 500
"""Messages handled per call, so a flood cannot starve the flight loop."""
_HEADER_LEN_V1 = ferry.HEADER_LEN_V1
_UNPARSABLE = (OSError, ValueError, TypeError, IndexError, KeyError, mavutil.mavlink.MAVError)
"""What pymavlink raises on malformed input (besides handing up BAD_DATA)."""


class _LossyWriter:
    """The ``file`` of our encoders: forwards a packet or, with probability ``loss``, drops it."""

    def __init__(self, conn: object, rng: np.random.Generator, loss: float) -> None:
        self._conn = conn
        self._rng = rng
        self._loss = loss

    def write(self, buf: bytes) -> None:
        if self._loss > 0.0 and self._rng.random() < self._loss:
            return
        try:
            self._conn.write(buf)  # type: ignore[attr-defined]
        except OSError as exc:
            # udpin without a peer yet, or a peer that went away: UDP semantics, drop.
            log.debug("write failed: %s", exc)


class Link:
    """One MAVLink endpoint carrying all our components.

    Parameters
    ----------
    url : str
        pymavlink connection string (``udpin:``, ``udpout:``, ``tcp:``, ``tcpin:``, serial).
    components : iterable of int
        Our component ids; each gets an encoder.
    rng : numpy.random.Generator
        Draws for the simulated packet loss.
    loss : float
        Share of incoming and of outgoing packets dropped [-].
    signing_key : bytes or None
        32-byte MAVLink 2 signing key; when given, unsigned traffic is refused.
    baud : int
        Serial line rate [bit/s] (``/dev/ttyUSB0`` style URLs; ignored by UDP/TCP).
    """

    def __init__(
        self,
        url: str,
        *,
        components: Iterable[int],
        rng: np.random.Generator,
        loss: float = 0.0,
        signing_key: bytes | None = None,
        baud: int = DEFAULT_BAUD,
    ) -> None:
        self.url = url
        problem = connection_problem(url)
        if problem is not None:
            raise SimInputError(f"connection {problem}")
        try:
            self.conn = mavutil.mavlink_connection(
                url,
                dialect=ferry_dialect.DIALECT,
                source_system=SYSTEM_ID,
                source_component=1,
                autoreconnect=True,
                baud=baud,
            )
        except (OSError, ValueError) as exc:  # serial.SerialException is an OSError
            raise SimInputError(f"connection {url!r}: cannot open it: {exc}") from None
        self._rng = rng
        self._loss = loss
        self._datagrams = isinstance(self.conn, mavutil.mavudp)
        writer = _LossyWriter(self.conn, rng, loss)
        self._encoders = {
            c: ferry.MAVLink(writer, srcSystem=SYSTEM_ID, srcComponent=c) for c in components
        }
        if signing_key is not None:
            self.conn.setup_signing(signing_key, sign_outgoing=True, allow_unsigned_callback=None)
            for enc in self._encoders.values():
                enc.signing = self.conn.mav.signing

    def send(self, out: Outgoing) -> None:
        """Encode and send one record from the component named in it."""
        getattr(self._encoders[out.component], out.name + "_send")(**out.fields)

    def send_all(self, outs: Iterable[Outgoing]) -> None:
        """Send several records in order."""
        for out in outs:
            self.send(out)

    def receive(self) -> list[object]:
        """Every complete, valid message waiting now (after simulated loss), oldest first."""
        got: list[object] = []
        while len(got) < _MAX_DRAIN:
            try:
                msgs = self._next_datagram() if self._datagrams else self._next_message()
            except _UNPARSABLE as exc:
                # A malformed frame must never stop the vehicle; pymavlink raises several kinds.
                log.debug("dropped unparsable input: %s", exc)
                continue
            if msgs is None:
                break
            for msg in msgs:
                if msg.get_type() == "BAD_DATA":
                    continue
                if self._loss > 0.0 and self._rng.random() < self._loss:
                    continue
                got.append(msg)
        return got

    def _next_message(self) -> list[Any] | None:
        # A byte stream (TCP, serial): pymavlink's parser carries a frame across reads.
        msg = self.conn.recv_msg()
        return None if msg is None else [msg]

    def _next_datagram(self) -> list[Any] | None:
        # UDP: a MAVLink frame never spans datagrams, so every datagram is parsed on its own.
        # pymavlink's UDP reader parses one message per datagram read and keeps the rest, and
        # an incomplete frame, for the next one: after garbage whose last bytes look like the
        # start of a long frame, the next datagrams (a GCS's request) were swallowed as its
        # payload, and a datagram holding several frames left a backlog behind in the parser.
        conn = self.conn
        data = conn.recv()
        if not data:
            return None
        if conn.first_byte:
            conn.auto_mavlink_version(data)
        mav = conn.mav
        mav.buf = bytearray()
        mav.buf_index = 0
        mav.expected_length = _HEADER_LEN_V1 + 2
        mav.have_prefix_error = False
        try:
            msgs = mav.parse_buffer(data) or []
        finally:
            mav.buf = bytearray()  # whatever is left of this datagram is not a frame
            mav.buf_index = 0
            mav.expected_length = _HEADER_LEN_V1 + 2
        for msg in msgs:
            conn.post_message(msg)
        return msgs

    def wait(self, timeout_s: float) -> None:
        """Block until input may be waiting or ``timeout_s`` passed."""
        if timeout_s > 0.0:
            self.conn.select(timeout_s)

    def close(self) -> None:
        """Close the connection (pymavlink's TCP port is None while it reconnects: nothing to
        close then, and its own close would raise AttributeError)."""
        if getattr(self.conn, "port", self) is None:
            return
        self.conn.close()


def read_signing_key(text: str) -> bytes:
    """A 32-byte key from 64 hex characters (surrounding whitespace ignored); raises ValueError."""
    hexkey = text.strip()
    if len(hexkey) != 64:
        raise ValueError(f"expected 64 hex characters, got {len(hexkey)}")
    return bytes.fromhex(hexkey)
