"""How soon ``ferry-sitl serve`` answers a mission download after a burst of garbage.

ArduPlane 4.6.2 answers the first mission download after ~194 k random and mutated frames
(/work/shared/ARDUPLANE.md). This starts ``ferry-sitl serve`` (single-node world, ``generate
--seed 3``) on a free 127.0.0.1 UDP port, uploads 3 items, times plain downloads, writes N
frames (default 190,000: random bytes, a third of them starting with the MAVLink 2 magic, and
HEARTBEAT / MISSION_COUNT frames with 1-3 bytes overwritten, seed 2024; a 10 ms pause every 500
frames), then sends ONE MISSION_REQUEST_LIST and times its answer and the whole download. The
machine's load average is recorded too (2 shared cores).

    .venv/bin/python benchmarks/bench_fuzz.py [--frames 190000] \
        [--out benchmarks/results/bench_fuzz.json]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import ferry_dialect

ferry_dialect.install()
from pymavlink import mavutil  # noqa: E402  (MAVLINK20 must be set by ferry_dialect first)

from sitl_sim.commands.generate import write_problem  # noqa: E402
from sitl_sim.core.problems import generate_problem  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
WAIT_S = 60.0
"""Give up on any one answer after this long [s]."""


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def answer(conn: mavutil.mavfile, types: list[str], timeout_s: float) -> object | None:
    """The next mission message of ``types`` for us (system 255, mission type 0)."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        msg = conn.recv_match(type=types, blocking=True, timeout=deadline - time.monotonic())
        if msg is not None and msg.target_system == 255 and msg.mission_type == 0:
            return msg
    return None


def download(conn: mavutil.mavfile) -> int:
    """A whole download, re-requesting on 0.25 s of silence; returns the item count."""
    deadline = time.monotonic() + WAIT_S
    count = None
    while count is None:
        if time.monotonic() > deadline:
            raise SystemExit("bench_fuzz: no MISSION_COUNT")
        conn.mav.mission_request_list_send(1, 1, 0)
        msg = answer(conn, ["MISSION_COUNT"], 0.25)
        count = None if msg is None else int(msg.count)
    got = 0
    while got < count:
        if time.monotonic() > deadline:
            raise SystemExit(f"bench_fuzz: download stuck at item {got}")
        conn.mav.mission_request_int_send(1, 1, got, 0)
        msg = answer(conn, ["MISSION_ITEM_INT"], 0.25)
        if msg is not None and msg.seq == got:
            got += 1
    conn.mav.mission_ack_send(1, 1, 0, 0)
    return count


def upload(conn: mavutil.mavfile, n: int) -> None:
    conn.mav.mission_count_send(1, 1, n, 0)
    deadline = time.monotonic() + WAIT_S
    while time.monotonic() < deadline:
        msg = answer(conn, ["MISSION_REQUEST", "MISSION_REQUEST_INT", "MISSION_ACK"], 1.0)
        if msg is None:
            conn.mav.mission_count_send(1, 1, n, 0)
        elif msg.get_type() == "MISSION_ACK":
            if msg.type != 0:
                raise SystemExit(f"bench_fuzz: upload refused ({msg.type})")
            return
        else:
            x, y = 401300000 + 10 * msg.seq, -1052400000 - 10 * msg.seq
            conn.mav.mission_item_int_send(1, 1, msg.seq, 6, 16, 0, 1, 0, 0, 0, 0, x, y, 30.0, 0)
    raise SystemExit("bench_fuzz: upload timed out")


def fuzz(conn: mavutil.mavfile, n: int, rng: np.random.Generator) -> None:
    good = conn.mav.heartbeat_encode(6, 8, 0, 0, 0).pack(conn.mav)
    cmd = conn.mav.mission_count_encode(1, 1, 3, 0).pack(conn.mav)
    for i in range(n):
        if i % 2:
            frame = bytearray(good if i % 4 == 1 else cmd)
            for _ in range(int(rng.integers(1, 4))):
                frame[int(rng.integers(0, len(frame)))] = int(rng.integers(0, 256))
        else:
            size = int(rng.integers(1, 280))
            frame = bytearray(rng.integers(0, 256, size=size, dtype=np.uint8).tobytes())
            if i % 6 == 0:
                frame[0] = 0xFD
        conn.write(bytes(frame))
        if i % 500 == 0:
            time.sleep(0.01)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--frames", type=int, default=190_000)
    parser.add_argument("--out", type=Path, default=ROOT / "benchmarks/results/bench_fuzz.json")
    args = parser.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="bench_fuzz_"))
    problem = generate_problem("single-node", rng=np.random.default_rng(3))
    world, _ = write_problem(problem, tmp, preset="single-node", seed=3)
    port = free_udp_port()
    argv = [sys.executable, "-m", "sitl_sim", "serve", str(world)]
    proc = subprocess.Popen(
        [*argv, "--link", f"udpin:127.0.0.1:{port}"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
    )
    try:
        assert proc.stderr is not None
        ready = proc.stderr.readline().decode(errors="replace")
        if "listening" not in ready:
            raise SystemExit(f"bench_fuzz: ferry-sitl serve did not start: {ready!r}")
        conn = mavutil.mavlink_connection(
            f"udpout:127.0.0.1:{port}", dialect="ferry", source_system=255, source_component=190
        )
        while conn.recv_match(type="HEARTBEAT", blocking=True, timeout=0.5) is None:
            conn.mav.heartbeat_send(6, 8, 0, 0, 0)
        upload(conn, 3)
        plain_s = []
        for _ in range(5):
            t0 = time.monotonic()
            download(conn)
            plain_s.append(time.monotonic() - t0)
        t0 = time.monotonic()
        fuzz(conn, args.frames, np.random.default_rng(2024))
        sent_s = time.monotonic() - t0
        t0 = time.monotonic()
        conn.mav.mission_request_list_send(1, 1, 0)
        first = answer(conn, ["MISSION_COUNT", "MISSION_ACK"], WAIT_S)
        first_s = time.monotonic() - t0
        download(conn)
        download_s = time.monotonic() - t0
        result = {
            "frames": args.frames,
            "sent_s": round(sent_s, 3),
            "plain_download_s": [round(t, 4) for t in plain_s],
            "first_answer": None if first is None else first.get_type(),
            "first_answer_type": None if first is None else getattr(first, "type", None),
            "first_answer_s": round(first_s, 4),
            "download_after_fuzz_s": round(download_s, 4),
            "alive": proc.poll() is None,
            "loadavg": list(os.getloadavg()),
            "machine": platform.machine(),
            "python": platform.python_version(),
        }
    finally:
        proc.terminate()
        try:
            proc.wait(5)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(5)
    print(json.dumps(result, indent=1))
    args.out.write_text(json.dumps(result, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
