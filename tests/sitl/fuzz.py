"""The fuzz burst and its timing, one copy for the tests and the benchmark.

``fuzz_frames`` is the garbage: random bytes (every third datagram starting with the MAVLink 2
magic) and HEARTBEAT / MISSION_COUNT frames of ours with 1-3 bytes overwritten (a few by the
same value: intact COUNTs that open an upload of ours). ``burst`` writes it with a 10 ms pause
every 500 frames, so most are parsed, not dropped by a full socket buffer. ``time_burst`` is the
measurement of ``benchmarks/bench_fuzz.py`` and of the real-ArduPlane test: plain downloads,
the burst, then ONE MISSION_REQUEST_LIST at once, the wall time to its first answer (the
backlog the vehicle still had to work through included) and to the end of the download.
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from tests.sitl.conftest import download  # installs the ferry dialect (MAVLink 2) first

FRAMES = 190_000
"""The benchmark's burst (ArduPlane 4.6.2 was first seen to shrug off ~194 k)."""
SEED = 2024


def fuzz_frames(mav: Any, n: int, rng: np.random.Generator) -> Iterator[bytes]:
    """``n`` garbage datagrams, packed by ``mav`` (a pymavlink MAVLink: our ids and sequence)."""
    good = mav.heartbeat_encode(6, 8, 0, 0, 0).pack(mav)
    cmd = mav.mission_count_encode(1, 1, 3, 0).pack(mav)
    for i in range(n):
        if i % 2:
            frame = bytearray(good if i % 4 == 1 else cmd)
            for _ in range(int(rng.integers(1, 4))):
                frame[int(rng.integers(0, len(frame)))] = int(rng.integers(0, 256))
        else:
            frame = bytearray(
                rng.integers(0, 256, size=int(rng.integers(1, 280)), dtype=np.uint8).tobytes()
            )
            if i % 6 == 0:
                frame[0] = 0xFD
        yield bytes(frame)


def burst(conn: Any, frames: Iterator[bytes]) -> None:
    """Write every frame, pausing 10 ms every 500."""
    for i, frame in enumerate(frames):
        conn.write(frame)
        if i % 500 == 0:
            time.sleep(0.01)


def first_answer(conn: Any, timeout_s: float) -> Any | None:
    """The first MISSION_COUNT or MISSION_ACK of the mission (type 0) addressed to us."""
    deadline = time.monotonic() + timeout_s
    while (left_s := deadline - time.monotonic()) > 0:
        msg = conn.recv_match(type=["MISSION_COUNT", "MISSION_ACK"], blocking=True, timeout=left_s)
        if msg is not None and msg.target_system == conn.mav.srcSystem and msg.mission_type == 0:
            return msg
    return None


@dataclass(frozen=True)
class BurstTiming:
    """What ``time_burst`` measured [s]."""

    frames: int
    sent_s: float
    """Writing the burst."""
    plain_download_s: list[float]
    """Whole downloads before the burst: the yardstick."""
    first_answer: str | None
    """MISSION_COUNT (answered) or MISSION_ACK (refused: ``first_answer_type``), None: silence."""
    first_answer_type: int | None
    first_answer_s: float
    """From the one request after the burst to its answer."""
    download_after_fuzz_s: float
    """From that request to the end of the whole download."""
    count: int
    """The mission's item count, the same before and after the burst."""

    def to_dict(self) -> dict[str, Any]:
        def rounded(v: Any) -> Any:
            return (
                round(v, 4)
                if isinstance(v, float)
                else [rounded(x) for x in v]
                if isinstance(v, list)
                else v
            )

        return {k: rounded(v) for k, v in asdict(self).items()}


def time_burst(
    conn: Any, *, frames: int = FRAMES, seed: int = SEED, wait_s: float = 60.0
) -> BurstTiming:
    """Five plain downloads, the burst, one list request and the whole download after it.

    ``conn`` is a ground station (system 255) that has heard the vehicle (1/1) holding a
    mission; ``wait_s`` bounds each wait (a hang guard: the result is the time measured)."""
    plain_s, count = [], -1
    for _ in range(5):
        t0 = time.monotonic()
        count = len(download(conn, timeout_s=wait_s))
        plain_s.append(time.monotonic() - t0)
    t0 = time.monotonic()
    burst(conn, fuzz_frames(conn.mav, frames, np.random.default_rng(seed)))
    sent_s = time.monotonic() - t0
    t0 = time.monotonic()
    conn.mav.mission_request_list_send(1, 1, 0)  # once: it must be answered
    first = first_answer(conn, wait_s)
    first_s = time.monotonic() - t0
    after = len(download(conn, timeout_s=wait_s))
    assert after == count, f"{count} items before the burst, {after} after"
    return BurstTiming(
        frames=frames,
        sent_s=sent_s,
        plain_download_s=plain_s,
        first_answer=None if first is None else first.get_type(),
        first_answer_type=None if first is None else getattr(first, "type", None),
        first_answer_s=first_s,
        download_after_fuzz_s=time.monotonic() - t0,
        count=count,
    )
