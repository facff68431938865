"""How soon ``ferry-sitl serve`` answers a mission download after a burst of garbage.

ArduPlane 4.6.2 answers the first mission download after ~194 k random and mutated frames
(docs/SITL.md, "Measured"; ``tests/arduplane/test_real_arduplane.py`` times both). This starts
``ferry-sitl serve`` (single-node world, ``generate --seed 3``) on a free 127.0.0.1 UDP port,
uploads 3 items, and runs ``tests/sitl/fuzz.py``'s ``time_burst``: 5 plain downloads, N frames
(default 190,000: random bytes, a third of them starting with the MAVLink 2 magic, and HEARTBEAT
/ MISSION_COUNT frames with 1-3 bytes overwritten, seed 2024; a 10 ms pause every 500 frames),
then ONE MISSION_REQUEST_LIST, timing its answer and the whole download. The machine's load
average is recorded too (2 shared cores).

    .venv/bin/python benchmarks/bench_fuzz.py [--frames 190000] \\
        [--out benchmarks/results/bench_fuzz.json]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))  # the burst and its timing are the tests' (tests/sitl/fuzz.py)

from sitl_sim.commands.generate import write_problem  # noqa: E402
from sitl_sim.core.problems import generate_problem  # noqa: E402
from tests.sitl.conftest import free_udp_port, gcs, start_sitl, stop, upload  # noqa: E402
from tests.sitl.fuzz import FRAMES, time_burst  # noqa: E402

ITEMS = [
    dict(
        seq=s,
        frame=6,
        command=16,
        current=0,
        autocontinue=1,
        param1=0.0,
        param2=0.0,
        param3=0.0,
        param4=0.0,
        x=401300000 + 10 * s,
        y=-1052400000 - 10 * s,
        z=30.0,
        mission_type=0,
    )
    for s in range(3)
]
"""Three waypoints near the shipped missions' origin."""


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--frames", type=int, default=FRAMES)
    parser.add_argument("--out", type=Path, default=ROOT / "benchmarks/results/bench_fuzz.json")
    args = parser.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="bench_fuzz_"))
    problem = generate_problem("single-node", rng=np.random.default_rng(3))
    world, _ = write_problem(problem, tmp, preset="single-node", seed=3)
    port = free_udp_port()
    proc = start_sitl(["serve", str(world), "--link", f"udpin:127.0.0.1:{port}"])
    try:
        conn = gcs(port)
        if upload(conn, ITEMS) != 0:
            raise SystemExit("bench_fuzz: the upload was refused")
        timing = time_burst(conn, frames=args.frames)
        result = {
            **timing.to_dict(),
            "alive": proc.poll() is None,
            "loadavg": list(os.getloadavg()),
            "machine": platform.machine(),
            "python": platform.python_version(),
        }
    finally:
        stop(proc)
    print(json.dumps(result, indent=1))
    args.out.write_text(json.dumps(result, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
