"""The fuzz burst and its timing, one copy for the tests and the benchmark.

``garbage`` is the project's one garbage generator; ``fuzz_frames`` is the burst's garbage: random
bytes (every third datagram starting with the MAVLink 2 magic) and HEARTBEAT / MISSION_COUNT frames
of ours with 1-3 bytes overwritten (a few by the same value: intact COUNTs that open an upload of
ours, which the vehicle then keeps open for its upload timeout). ``burst`` writes it with a 10 ms
pause every 500 frames, so most are parsed, not dropped by a full socket buffer. ``after_burst``
waits until the vehicle has worked through the burst, then sends ONE mission list request and times
its answer and the whole download. ``time_burst`` is the measurement of
``benchmarks/bench_fuzz.py`` and of the real-ArduPlane test: plain downloads, the burst,
``after_burst``.
"""

from __future__ import annotations

import time
from collections.abc import Iterator, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from sitl_sim.commands.generate import write_problem
from sitl_sim.core.problems import generate_problem
from tests.sitl.conftest import download, free_udp_port, gcs, items, start_sitl, stop, upload

FRAMES = 190_000
"""The benchmark's burst (a size ArduPlane 4.6.2 was first tried with, ~194 k)."""
SEED = 2024
BARRIER_RESEND_S = 0.5
"""``after_burst`` sends its barrier request again after this much silence [s]."""


def garbage(samples: Sequence[bytes], n: int, rng: np.random.Generator) -> Iterator[bytes]:
    """``n`` garbage datagrams: odd ones a frame of ``samples`` (in turn) with 1-3 bytes
    overwritten by random values (sometimes the same value: the frame stays intact), even ones
    1-279 random bytes, every sixth of all starting with the MAVLink 2 magic 0xFD.

    The project's one garbage generator: the fuzz burst here (frames of ours to the vehicle)
    and the hostile proxy's flood (``tests/daemon/hostile_proxy.py``: the vehicle's report
    frames to the ground station)."""
    for i in range(n):
        if i % 2:
            frame = bytearray(samples[(i // 2) % len(samples)])
            for _ in range(int(rng.integers(1, 4))):
                frame[int(rng.integers(0, len(frame)))] = int(rng.integers(0, 256))
        else:
            frame = bytearray(
                rng.integers(0, 256, size=int(rng.integers(1, 280)), dtype=np.uint8).tobytes()
            )
            if i % 6 == 0:
                frame[0] = 0xFD
        yield bytes(frame)


def fuzz_frames(mav: Any, n: int, rng: np.random.Generator) -> Iterator[bytes]:
    """``n`` garbage datagrams, packed by ``mav`` (a pymavlink MAVLink: our ids and sequence):
    ``garbage`` of a HEARTBEAT and a MISSION_COUNT(3) of ours, alternately."""
    good = mav.heartbeat_encode(6, 8, 0, 0, 0).pack(mav)
    cmd = mav.mission_count_encode(1, 1, 3, 0).pack(mav)
    return garbage((good, cmd), n, rng)


def burst(conn: Any, frames: Iterator[bytes]) -> None:
    """Write every frame, pausing 10 ms every 500."""
    for i, frame in enumerate(frames):
        conn.write(frame)
        if i % 500 == 0:
            time.sleep(0.01)


@dataclass(frozen=True)
class AfterBurst:
    """What ``after_burst`` saw [s], timed from the end of the burst."""

    backlog_s: float
    """Until the vehicle answered a rally-list request: it had parsed the whole burst."""
    first: Any
    """The first MISSION_COUNT / MISSION_ACK of the mission addressed to us after the ONE list
    request; None: none within the wait."""
    first_s: float
    """From that request to ``first``."""
    stale_requests: int
    """MISSION_REQUESTs to us meanwhile: an upload of ours that the burst opened."""
    total_s: float
    """To the end of the whole download."""


def after_burst(conn: Any, *, timeout_s: float, cut_frame: bool = False) -> AfterBurst:
    """From the end of a burst: wait until the vehicle has worked through it, then download.

    Barrier: datagrams from one socket are handled in order, so once the vehicle answers a
    rally-list request (no mission transfer touches it; sent again every BARRIER_RESEND_S: one
    may be lost to a socket buffer the burst filled) it has parsed the whole burst. Then ONE
    MISSION_REQUEST_LIST (``cut_frame``: after the start of a frame that claims a 255-byte
    payload and is cut short by its datagram: a parser that carries it into the next datagram
    swallows the request), and the whole download (re-requesting on silence).
    """
    t0 = time.monotonic()
    deadline = t0 + timeout_s
    stale_requests = 0

    def answer(mission_type: int) -> Any | None:
        # The next MISSION_COUNT / MISSION_ACK of this mission type addressed to us.
        nonlocal stale_requests
        until = min(deadline, time.monotonic() + BARRIER_RESEND_S)
        while time.monotonic() < until:
            msg = conn.recv_match(
                type=["MISSION_COUNT", "MISSION_ACK", "MISSION_REQUEST"],
                blocking=True,
                timeout=until - time.monotonic(),
            )
            if msg is None or msg.target_system != conn.mav.srcSystem:
                continue
            if msg.get_type() == "MISSION_REQUEST":
                stale_requests += 1
            elif msg.mission_type == mission_type:
                return msg
        return None

    barrier = None
    while barrier is None and time.monotonic() < deadline:
        conn.mav.mission_request_list_send(1, 1, 2)
        barrier = answer(2)
    assert barrier is not None, "the vehicle did not come back from the burst"
    backlog_s = time.monotonic() - t0
    if cut_frame:
        conn.write(b"\xfd\xff\x00\x00\x07")
    t1 = time.monotonic()
    conn.mav.mission_request_list_send(1, 1, 0)  # once: it must be answered
    first = None
    while first is None and time.monotonic() < deadline:
        first = answer(0)
    first_s = time.monotonic() - t1
    download(conn, timeout_s=max(deadline - time.monotonic(), 0.0))
    return AfterBurst(backlog_s, first, first_s, stale_requests, time.monotonic() - t0)


@dataclass(frozen=True)
class BurstTiming:
    """What ``time_burst`` measured [s]."""

    frames: int
    sent_s: float
    """Writing the burst."""
    plain_download_s: list[float]
    """Whole downloads before the burst: the yardstick."""
    backlog_s: float
    """From the end of the burst until the vehicle had parsed all of it (``after_burst``)."""
    first_answer: str | None
    """To the ONE list request after that: MISSION_COUNT (answered) or MISSION_ACK (refused,
    ``first_answer_type``); None: no answer."""
    first_answer_type: int | None
    first_answer_s: float
    """From that request to its answer."""
    stale_requests: int
    """MISSION_REQUESTs for an upload of ours that the burst opened."""
    download_after_fuzz_s: float
    """From the end of the burst to the end of the whole download."""
    count: int
    """The mission's item count, the same before and after the burst."""

    def to_dict(self) -> dict[str, Any]:
        def rounded(v: Any) -> Any:
            if isinstance(v, list):
                return [rounded(x) for x in v]
            return round(v, 4) if isinstance(v, float) else v

        return {k: rounded(v) for k, v in asdict(self).items()}


def time_burst(
    conn: Any, *, frames: int = FRAMES, seed: int = SEED, wait_s: float = 60.0
) -> BurstTiming:
    """Five plain downloads, the burst, then ``after_burst``.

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
    after = after_burst(conn, timeout_s=wait_s)
    held = len(download(conn, timeout_s=wait_s))
    assert held == count, f"{count} items before the burst, {held} after"
    return BurstTiming(
        frames=frames,
        sent_s=sent_s,
        plain_download_s=plain_s,
        backlog_s=after.backlog_s,
        first_answer=None if after.first is None else after.first.get_type(),
        first_answer_type=None if after.first is None else getattr(after.first, "type", None),
        first_answer_s=after.first_s,
        stale_requests=after.stale_requests,
        download_after_fuzz_s=after.total_s,
        count=count,
    )


def time_serve_burst(workdir: Path, *, frames: int = FRAMES) -> tuple[BurstTiming, bool]:
    """``time_burst`` against a fresh ``ferry-sitl serve`` on a free 127.0.0.1 UDP port (the
    single-node world of ``generate --seed 3``, written into ``workdir``) holding 3 waypoints,
    and whether it was still alive after; stopped by its PID."""
    problem = generate_problem("single-node", rng=np.random.default_rng(3))
    world, _ = write_problem(problem, workdir, preset="single-node", seed=3)
    port = free_udp_port()
    proc = start_sitl(["serve", str(world), "--link", f"udpin:127.0.0.1:{port}"])
    try:
        conn = gcs(port)
        assert upload(conn, items(3)) == 0, "the upload was refused"
        return time_burst(conn, frames=frames), proc.poll() is None
    finally:
        stop(proc)
