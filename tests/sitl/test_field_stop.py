"""``ferry-sitl field`` stops on SIGTERM even while its TCP autopilot link is gone.

ArduPlane's SITL exits when its parent process exits; the field's TCP link to it then sits in
pymavlink's reconnect loop (inside the receive call, "Connection refused sleeping"), which
does not come back to the field's stop flag. Seen against ArduPlane 4.6.2: 8 s after SIGTERM the
field was still running (SIGKILLed then); when its loop did come back, closing the link pymavlink
was reconnecting raised AttributeError: a traceback and exit 1. Loopback only; every process
stopped by its PID.
"""

from __future__ import annotations

import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
WORLD = ROOT / "missions" / "field_scale" / "world.yaml"


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def test_sigterm_stops_the_field_while_its_tcp_autopilot_is_gone() -> None:
    listener = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    listener.bind(("127.0.0.1", 0))
    listener.listen(1)
    listener.settimeout(60.0)
    port = listener.getsockname()[1]
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "sitl_sim",
            "field",
            str(WORLD),
            "--autopilot",
            f"tcp:127.0.0.1:{port}",
            "--link",
            f"udpin:127.0.0.1:{_free_udp_port()}",
        ],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
    )
    try:
        conn, _ = listener.accept()  # the field connected: the "autopilot" now goes away
        conn.recv(4096)  # its first HEARTBEAT, so the field is in its loop
        conn.close()
        listener.close()
        out = b""
        deadline_s = time.monotonic() + 60.0
        while b"Connection refused" not in out and time.monotonic() < deadline_s:
            out += proc.stdout.read1(4096)  # type: ignore[union-attr]
        assert b"Connection refused" in out  # inside pymavlink's reconnect loop
        proc.send_signal(signal.SIGTERM)
        rc = proc.wait(60.0)
        out += proc.stdout.read()  # type: ignore[union-attr]
        # A clean stop (0) when the loop came back to its flag between two retries, else
        # interrupted after STOP_GRACE_S (130); never the traceback of closing a link that
        # pymavlink was reconnecting (its port None: AttributeError, exit 1).
        assert rc in (0, 130), out.decode(errors="replace")[-800:]
        assert b"Traceback" not in out
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(10.0)
        listener.close()
