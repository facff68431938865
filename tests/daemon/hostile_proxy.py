"""A hostile vehicle for the daemon tests: the real ``ferry-sitl serve`` behind a lying UDP proxy.

The SITL is a plausible ArduPlane-like vehicle; the proxy between it and the ground station
(127.0.0.1 only) tells one scripted lie per tour attempt, keyed by (TOUR_ID, attempt). It
reads the attempt from the GCS's own radio param sets: every attempt's fresh NONCE_HI/NONCE_LO
starts a new attempt of the TOUR_ID set after it. The liar knows everything the GCS sent it
(the nonce included), so a relabelled report carries the current nonce: only the GCS's own
observations can refuse it.

Lies (``LIES``): values (NaN, ±inf, negative, absurd) written into the report records; an earlier
tour's report relabelled and sent right after the tour starts; a conflicting duplicate node record;
a bit-identical re-send of the tour's previous attempt; a PARAM_VALUE echo typed INT32; silence (no
report at all); a flood of garbage and mutated report frames (``tests/sitl/fuzz.py``'s
``garbage``); a flood of valid frames (another system's HEARTBEATs, report records of this tour
under other nonces, STATUSTEXTs) as the tour starts; a blackout (nothing from the vehicle for
``BLACKOUT_S``) as the tour starts; an extra node record (a node the mission does not have, same
tour and nonce).
"""

from __future__ import annotations

import math
import random
import select
import socket
import threading
import time
from collections.abc import Callable
from typing import Any

import numpy as np

import ferry_dialect

ferry_dialect.install()
from pymavlink.dialects.v20 import ferry  # noqa: E402

from tests.sitl.fuzz import garbage  # noqa: E402

RADIO, AUTOPILOT = 191, 1
REPORT = ("FERRY_TOUR_SUMMARY", "FERRY_TOUR_NODE")


def _set(field: str, value: Callable[[Any], float], kind: str) -> Callable[[Any], list[Any]]:
    def lie(msg: Any) -> list[Any]:
        if msg.get_type() == kind:
            setattr(msg, field, value(getattr(msg, field)))
        return [msg]

    return lie


LIES: dict[str, Callable[[Any], list[Any]]] = {
    "nan_energy": _set("energy_j", lambda _: math.nan, "FERRY_TOUR_NODE"),
    "inf_length": _set("length_m", lambda _: math.inf, "FERRY_TOUR_SUMMARY"),
    "negative_energy": _set("energy_j", lambda e: -abs(e) - 1.0, "FERRY_TOUR_NODE"),
    "absurd_length": _set("length_m", lambda _: 1e30, "FERRY_TOUR_SUMMARY"),
    "nan_eligibility": _set("eligibility_p_target", lambda _: math.nan, "FERRY_TOUR_NODE"),
    "negative_duration": _set("duration_s", lambda _: -1.0, "FERRY_TOUR_SUMMARY"),
    "silence": lambda msg: [],
}
"""Record rewrites: the lie applied to every report record (re-sends included) of the attempt."""
EVENT_LIES = (
    "relabel_early",
    "conflicting_node",
    "replay_previous_attempt",
    "int32_echo",
    "garbage_flood",
    "valid_flood",
    "blackout",
    "extra_node",
)
"""Lies that are not a rewrite of one record (the proxy acts on its own)."""
BLACKOUT_S = 10.0
"""The blackout: this long [s wall] nothing from the vehicle reaches the GCS, over three times
the GCS's heartbeat-loss limit (3 s), so the gap is seen however late the GCS gets to run."""
FLOOD = 3000
"""Frames in a flood."""


class HostileProxy(threading.Thread):
    """Forwards GCS (``gcs_port``, a ``udpin`` there) <-> SITL (``sitl_port``, its ``udpout``).

    ``script`` maps (tour_id, attempt) to a lie name (``LIES`` or ``EVENT_LIES``); ``told``
    lists (tour_id, attempt, lie) as each was told. ``stop()`` joins it (bounded lifetime).
    """

    def __init__(
        self,
        *,
        gcs_port: int,
        script: dict[tuple[int, int], str],
        lifetime_s: float = 600.0,
        seed: int = 7,
    ) -> None:
        super().__init__(daemon=True)
        self.script = dict(script)
        self.told: list[tuple[int, int, str]] = []
        self._gcs = ("127.0.0.1", gcs_port)
        self.to_gcs = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.to_gcs.bind(("127.0.0.1", 0))
        self.from_sitl = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.from_sitl.bind(("127.0.0.1", 0))
        self.sitl_port = int(self.from_sitl.getsockname()[1])
        self._sitl_addr: tuple[str, int] | None = None
        self._lifetime_s = lifetime_s
        self._halt = threading.Event()
        self._rng = random.Random(seed)
        self._garbage_rng = np.random.default_rng(seed)
        self._parse = ferry.MAVLink(None)
        self._parse.robust_parsing = True
        self._nonce = [0, 0]
        self._nonces: dict[int, list[int]] = {}
        """tour_id -> the nonces its attempts carried, in order."""
        self.current: tuple[int, int] = (-1, 0)
        """(tour_id, attempt) of the last TOUR_ID set."""
        self._raw: dict[tuple[int, int], list[bytes]] = {}
        """(tour_id, attempt) -> the first report packets the SITL sent, bit for bit."""
        self._injected: set[tuple[int, int]] = set()
        self._blackout_until_s = -math.inf
        self.dropped = 0
        """Datagrams from the vehicle dropped by blackouts."""

    def stop(self) -> None:
        self._halt.set()
        self.join(timeout=5.0)
        self.to_gcs.close()
        self.from_sitl.close()

    # -- the loop ---------------------------------------------------------------------------
    def run(self) -> None:
        end_s = time.monotonic() + self._lifetime_s
        socks = [self.to_gcs, self.from_sitl]
        while not self._halt.is_set() and time.monotonic() < end_s:
            ready, _, _ = select.select(socks, [], [], 0.05)
            for sock in ready:
                try:
                    data, addr = sock.recvfrom(65535)
                except OSError:
                    continue
                if sock is self.from_sitl:
                    self._sitl_addr = addr
                    outs = self._from_sitl(data)
                    if time.monotonic() < self._blackout_until_s:
                        self.dropped += 1
                        continue
                    for out in outs:
                        self.to_gcs.sendto(out, self._gcs)
                elif self._sitl_addr is not None:
                    self._from_gcs(data)
                    self.from_sitl.sendto(data, self._sitl_addr)

    def _decode(self, data: bytes) -> Any:
        try:
            msgs = self._parse.parse_buffer(data) or []
        except Exception:
            return None
        return msgs[0] if len(msgs) == 1 and msgs[0].get_type() != "BAD_DATA" else None

    def _from_gcs(self, data: bytes) -> None:
        msg = self._decode(data)
        if msg is None or msg.get_type() != "PARAM_SET" or msg.target_component != RADIO:
            return
        name = msg.param_id.rstrip("\0") if isinstance(msg.param_id, str) else msg.param_id
        if name == "NONCE_HI":
            self._nonce[0] = int(msg.param_value)
        elif name == "NONCE_LO":
            self._nonce[1] = int(msg.param_value)
        elif name == "TOUR_ID":
            tour, nonce = int(msg.param_value), self.nonce
            seen = self._nonces.setdefault(tour, [])
            if nonce not in seen:
                seen.append(nonce)
            self.current = (tour, seen.index(nonce) + 1)

    @property
    def nonce(self) -> int:
        """The nonce the GCS last set (the liar knows it)."""
        return self._nonce[0] << 24 | self._nonce[1]

    def _attempt(self, tour_id: int, nonce: int) -> int:
        seen = self._nonces.get(tour_id, [])
        return seen.index(nonce) + 1 if nonce in seen else 0

    def _tell(self, key: tuple[int, int], lie: str) -> None:
        if (*key, lie) not in self.told:
            self.told.append((*key, lie))

    # -- lies -------------------------------------------------------------------------------
    def _from_sitl(self, data: bytes) -> list[bytes]:
        msg = self._decode(data)
        if msg is None:
            return [data]
        kind, comp = msg.get_type(), msg.get_srcComponent()
        lie = self.script.get(self.current)
        if (
            kind == "PARAM_VALUE"
            and comp == RADIO
            and lie == "int32_echo"
            and msg.param_id.rstrip("\0") == "TOUR_ID"
        ):
            self._tell(self.current, lie)
            msg.param_type = 6  # MAV_PARAM_TYPE_INT32
            return [self._pack(msg)]
        if kind == "MISSION_ITEM_REACHED" and comp == AUTOPILOT and msg.seq == 1:
            return [data, *self._on_tour_start(lie)]
        if kind not in REPORT or comp != RADIO:
            return [data]
        key = (int(msg.tour_id), self._attempt(int(msg.tour_id), int(msg.nonce)))
        self._raw.setdefault(key, [])
        if len(self._raw[key]) < 8:
            self._raw[key].append(data)
        lie = self.script.get(key)
        out: list[bytes] = []
        if lie == "replay_previous_attempt" and key not in self._injected:
            self._injected.add(key)
            self._tell(key, lie)
            out += self._raw.get((key[0], key[1] - 1), [])
        if lie in LIES:
            self._tell(key, lie)
            return out + [self._pack(m) for m in LIES[lie](msg)]
        if lie == "extra_node" and kind == "FERRY_TOUR_NODE":
            # The same record again as one more node (index and component past the last).
            self._tell(key, lie)
            extra = self._decode(data)
            extra.node_index = msg.node_count
            extra.node_component = msg.node_component + msg.node_count
            return [*out, data, self._pack(extra)]
        if lie == "conflicting_node" and kind == "FERRY_TOUR_NODE":
            self._tell(key, lie)
            twin = self._decode(data)
            twin.energy_j = msg.energy_j + 1.0
            return [*out, data, self._pack(twin)]
        return [*out, data]

    def _on_tour_start(self, lie: str | None) -> list[bytes]:
        key = self.current
        if key in self._injected:
            return []
        if lie == "relabel_early":
            # The previous tour's report (its last attempt), relabelled as this attempt's.
            prev = max((k for k in self._raw if k[0] == key[0] - 1), default=None)
            if prev is None:
                return []
            self._injected.add(key)
            self._tell(key, lie)
            out = []
            for raw in self._raw[prev]:
                m = self._decode(raw)
                m.tour_id, m.nonce = key[0], self.nonce
                out.append(self._pack(m))
            return out
        if lie == "garbage_flood":
            self._injected.add(key)
            self._tell(key, lie)
            return self._garbage(2000)
        if lie == "valid_flood":
            self._injected.add(key)
            self._tell(key, lie)
            return self._valid_flood(key[0], FLOOD)
        if lie == "blackout":
            self._injected.add(key)
            self._tell(key, lie)
            self._blackout_until_s = time.monotonic() + BLACKOUT_S
        return []

    def _valid_flood(self, tour_id: int, n: int) -> list[bytes]:
        # Well-formed frames, CRC and all: another system's HEARTBEATs, STATUSTEXTs from the
        # radio, and earlier report records relabelled with this tour but other nonces.
        other = ferry.MAVLink(None, srcSystem=42, srcComponent=1)
        radio = ferry.MAVLink(None, srcSystem=1, srcComponent=RADIO)
        records = [self._decode(raw) for raws in self._raw.values() for raw in raws]
        out: list[bytes] = []
        for k in range(n):
            if k % 3 == 0:
                out.append(bytes(other.heartbeat_encode(1, 3, 0, 0, 4).pack(other)))
            elif k % 3 == 1 or not records:
                text = f"flood {k}".encode()
                out.append(bytes(radio.statustext_encode(6, text).pack(radio)))
            else:
                m = records[k % len(records)]
                m.tour_id, m.nonce = tour_id, self._rng.getrandbits(48) | 1
                out.append(self._pack(m))
        return out

    def _garbage(self, n: int) -> list[bytes]:
        # The project's fuzz garbage (random bytes, real frames with bytes overwritten: CRC
        # failures, bad lengths) of the vehicle's own report frames.
        sample = [raw for raws in self._raw.values() for raw in raws] or [b"\xfd" + bytes(20)]
        return list(garbage(sample, n, self._garbage_rng))

    @staticmethod
    def _pack(msg: Any) -> bytes:
        enc = ferry.MAVLink(
            None, srcSystem=msg.get_srcSystem(), srcComponent=msg.get_srcComponent()
        )
        enc.seq = msg.get_seq()
        return bytes(msg.pack(enc))
