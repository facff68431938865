"""How soon ``ferry-sitl serve`` answers a mission download after a burst of garbage.

This starts ``ferry-sitl serve`` (single-node world, ``generate --seed 3``) on a free 127.0.0.1
UDP port, uploads 3 items, and runs ``tests/sitl/fuzz.py``'s ``time_burst``: 5 plain downloads,
N frames (default 190,000: random bytes, a third of them starting with the MAVLink 2 magic, and
HEARTBEAT / MISSION_COUNT frames with 1-3 bytes overwritten, seed 2024; a 10 ms pause every 500
frames), a barrier (a rally-list request, again every 0.5 s, until answered: the SITL has worked
through the burst), then ONE MISSION_REQUEST_LIST, timing its answer and the whole download.
The machine's load average is recorded too (2 shared cores). The same measurement against
ArduPlane 4.6.2 is ``tests/arduplane/test_real_arduplane.py`` (docs/SITL.md, "Measured").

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

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))  # the burst and its timing are the tests' (tests/sitl/fuzz.py)

from tests.sitl.fuzz import FRAMES, time_serve_burst  # noqa: E402


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--frames", type=int, default=FRAMES)
    parser.add_argument("--out", type=Path, default=ROOT / "benchmarks/results/bench_fuzz.json")
    args = parser.parse_args()
    workdir = Path(tempfile.mkdtemp(prefix="bench_fuzz_"))
    timing, alive = time_serve_burst(workdir, frames=args.frames)
    result = {
        **timing.to_dict(),
        "alive": alive,
        "loadavg": list(os.getloadavg()),
        "machine": platform.machine(),
        "python": platform.python_version(),
    }
    print(json.dumps(result, indent=1))
    args.out.write_text(json.dumps(result, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
