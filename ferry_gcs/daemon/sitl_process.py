"""The bundled simulator: ``ferry-sitl serve`` as a child process, always stopped by its PID.

The GCS never imports ``sitl_sim``; it starts ``python -m sitl_sim serve WORLD --link
udpout:127.0.0.1:PORT --speedup max --seed S`` and talks MAVLink to it. Readiness is a
handshake, not a guess at how long a start takes: the SITL prints one line to stderr once its
link is open, and the session then waits for its autopilot's HEARTBEAT on the GCS's link. The
wait for the line is bounded generously (``READY_TIMEOUT_S``; a loaded machine can take tens of
seconds to import numpy and pymavlink) and ends at once, with the child's own words, when the
child exits; a child that is alive but has used no CPU for ``STALL_S`` is reported as stuck.
``stop()`` sends SIGTERM, waits,
then SIGKILLs, to that one PID only; it runs at exit, on Ctrl-C and on errors alike because
``BundledSitl`` is a context manager and ``stop`` is idempotent.
"""

from __future__ import annotations

import io
import logging
import os
import selectors
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Sequence
from pathlib import Path
from types import TracebackType

from ferry_gcs.errors import LinkError

__all__ = ["BundledSitl", "free_udp_port"]

log = logging.getLogger(__name__)

READY_TIMEOUT_S = 180.0
"""At most this long [s] for the SITL's readiness line (a start takes ~1 s on an idle machine)."""
STALL_S = 30.0
"""A child that has not written its readiness line and used no CPU for this long [s] is stuck."""
STOP_TIMEOUT_S = 3.0
READY_MARK = "listening on "
"""What ``ferry-sitl serve``'s readiness line holds."""


def _die_with_parent() -> None:
    # Linux: the child gets SIGTERM when the GCS dies, even by SIGKILL (no orphaned SITL).
    if not sys.platform.startswith("linux"):
        return
    import ctypes

    pr_set_pdeathsig = 1
    ctypes.CDLL("libc.so.6", use_errno=True).prctl(pr_set_pdeathsig, signal.SIGTERM)


def _cpu_seconds(pid: int) -> float | None:
    """CPU time [s] the process has used (Linux /proc), or None where that cannot be read."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except (OSError, IndexError):
        return None
    # utime and stime are fields 14 and 15 of stat(5); [0] here is field 3 (the state).
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _ready_line(buf: bytes) -> str | None:
    """The SITL's readiness line (``ferry-sitl serve: listening on URL``) among complete lines.

    Anything else it writes first (a warning, or the one-line error before it exits 2) is not.
    """
    for raw in buf.split(b"\n")[:-1]:
        line = raw.decode(errors="replace").strip()
        if READY_MARK in line:
            return line
    return None


def free_udp_port() -> int:
    """A UDP port on 127.0.0.1 that nothing is bound to right now."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


class BundledSitl:
    """One ``ferry-sitl serve`` child process.

    Parameters
    ----------
    world : Path
        The world file the simulator flies.
    port : int
        The GCS's ``udpin`` port on 127.0.0.1; the SITL sends to it (``udpout``).
    seed : int
        The SITL's seed (its tour draws derive from (seed, TOUR_ID)).
    extra_args : sequence of str
        More ``serve`` flags (``--loss 0.2``, ``--signing-key-file F``).
    log_path : Path or None
        Where the child's stderr goes after the readiness line (None: discarded).
    """

    def __init__(
        self,
        world: Path,
        *,
        port: int,
        seed: int,
        extra_args: Sequence[str] = (),
        log_path: Path | None = None,
    ) -> None:
        self.world = Path(world)
        self.port = port
        self.seed = seed
        self.extra_args = tuple(extra_args)
        self.log_path = log_path
        self.proc: subprocess.Popen[bytes] | None = None
        self.ready_line = ""
        """The child's readiness line, once ``start`` has seen it."""

    @property
    def argv(self) -> list[str]:
        """The child's command line."""
        return [
            sys.executable,
            "-m",
            "sitl_sim",
            "serve",
            str(self.world),
            "--link",
            f"udpout:127.0.0.1:{self.port}",
            "--speedup",
            "max",
            "--seed",
            str(self.seed),
            *self.extra_args,
        ]

    @property
    def pid(self) -> int | None:
        """The child's PID while it runs."""
        return None if self.proc is None else self.proc.pid

    def start(self, *, ready_timeout_s: float = READY_TIMEOUT_S) -> None:
        """Start the child and wait for its readiness line on stderr."""
        log.info("starting bundled SITL: %s", " ".join(self.argv))
        self.proc = subprocess.Popen(
            self.argv,
            stdin=subprocess.DEVNULL,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            preexec_fn=_die_with_parent,
        )
        try:
            line = self._read_ready_line(ready_timeout_s)
        except BaseException:
            self.stop()
            raise
        self.ready_line = line
        log.info("bundled SITL ready (pid %d): %s", self.proc.pid, line)
        self._drain_stderr()

    def _read_ready_line(self, timeout_s: float) -> str:
        assert self.proc is not None and self.proc.stderr is not None
        sel = selectors.DefaultSelector()
        sel.register(self.proc.stderr, selectors.EVENT_READ)
        start_s = time.monotonic()
        cpu_s, progress_s = _cpu_seconds(self.proc.pid), start_s
        buf = b""
        try:
            while _ready_line(buf) is None:
                now_s = time.monotonic()
                cpu_now_s = _cpu_seconds(self.proc.pid)
                if cpu_now_s is None or cpu_now_s != cpu_s:  # None: no /proc, no stall test
                    cpu_s, progress_s = cpu_now_s, now_s
                if now_s - start_s >= timeout_s or now_s - progress_s >= STALL_S:
                    raise LinkError(self._not_ready(now_s - start_s, now_s - progress_s, buf))
                if not sel.select(timeout=0.5):
                    continue
                chunk = os.read(self.proc.stderr.fileno(), 4096)
                if not chunk:
                    rc = self.proc.wait(timeout=STOP_TIMEOUT_S)
                    said = buf.decode(errors="replace").strip() or "nothing"
                    raise LinkError(f"bundled SITL exited with {rc} before it was ready: {said}")
                buf += chunk
        finally:
            sel.close()
        return _ready_line(buf) or ""

    def _not_ready(self, waited_s: float, idle_s: float, said: bytes) -> str:
        load = ", ".join(f"{x:.1f}" for x in os.getloadavg())
        why = (
            f"stuck: no CPU used for {idle_s:.0f} s"
            if idle_s >= STALL_S
            else f"not ready within {waited_s:.0f} s"
        )
        text = said.decode(errors="replace").strip()
        return (
            f"bundled SITL (pid {self.pid}) {why}: no readiness line on its stderr "
            f"(load average {load}); it said: {text or 'nothing'}"
        )

    def _drain_stderr(self) -> None:
        # A full stderr pipe would block the child, so a small thread copies the rest of its
        # stderr to the log file (or /dev/null) until the child closes it.
        assert self.proc is not None and self.proc.stderr is not None
        sink = open(self.log_path, "ab") if self.log_path else open(os.devnull, "wb")
        src = self.proc.stderr
        # stderr=PIPE with the default buffering is a BufferedReader (read1: what is there now).
        assert isinstance(src, io.BufferedIOBase)

        def _copy() -> None:
            with sink:
                for chunk in iter(lambda: src.read1(4096), b""):
                    sink.write(chunk)
                    sink.flush()

        threading.Thread(target=_copy, name="sitl-stderr", daemon=True).start()

    def alive(self) -> bool:
        """Whether the child is still running."""
        return self.proc is not None and self.proc.poll() is None

    def stop(self) -> int | None:
        """SIGTERM the child by PID, wait, SIGKILL if needed; return its exit code."""
        proc, self.proc = self.proc, None
        if proc is None:
            return None
        if proc.poll() is None:
            proc.terminate()
            try:
                proc.wait(timeout=STOP_TIMEOUT_S)
            except subprocess.TimeoutExpired:
                log.warning("bundled SITL (pid %d) ignored SIGTERM; killing it", proc.pid)
                proc.kill()
                proc.wait(timeout=STOP_TIMEOUT_S)
        log.info("bundled SITL (pid %d) stopped: exit %s", proc.pid, proc.returncode)
        return proc.returncode

    def kill(self) -> None:
        """SIGKILL the child by PID (a crash, for fault tests); ``start`` brings it back."""
        proc, self.proc = self.proc, None
        if proc is not None and proc.poll() is None:
            proc.kill()
            proc.wait(timeout=STOP_TIMEOUT_S)

    def __enter__(self) -> BundledSitl:
        self.start()
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.stop()
