"""The bundled simulator: ``ferry-sitl serve`` as a child process, always stopped by its PID.

The GCS never imports ``sitl_sim``; it starts ``python -m sitl_sim serve WORLD --link
udpout:127.0.0.1:PORT --speedup max --seed S`` and talks MAVLink to it. The SITL prints one line
to stderr once it is listening; we wait (bounded) for that line. ``stop()`` sends SIGTERM, waits,
then SIGKILLs, to that one PID only; it runs at exit, on Ctrl-C and on errors alike because
``BundledSitl`` is a context manager and ``stop`` is idempotent.
"""

from __future__ import annotations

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

READY_TIMEOUT_S = 20.0
STOP_TIMEOUT_S = 3.0


def _die_with_parent() -> None:
    # Linux: the child gets SIGTERM when the GCS dies, even by SIGKILL (no orphaned SITL).
    if not sys.platform.startswith("linux"):
        return
    import ctypes

    pr_set_pdeathsig = 1
    ctypes.CDLL("libc.so.6", use_errno=True).prctl(pr_set_pdeathsig, signal.SIGTERM)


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
        log.info("bundled SITL ready (pid %d): %s", self.proc.pid, line)
        self._drain_stderr()

    def _read_ready_line(self, timeout_s: float) -> str:
        assert self.proc is not None and self.proc.stderr is not None
        sel = selectors.DefaultSelector()
        sel.register(self.proc.stderr, selectors.EVENT_READ)
        deadline = time.monotonic() + timeout_s
        buf = b""
        try:
            while b"\n" not in buf:
                left_s = deadline - time.monotonic()
                if left_s <= 0:
                    raise LinkError(f"bundled SITL not ready within {timeout_s:.0f} s")
                if not sel.select(timeout=min(left_s, 0.5)):
                    continue
                chunk = os.read(self.proc.stderr.fileno(), 4096)
                if not chunk:
                    rc = self.proc.wait(timeout=STOP_TIMEOUT_S)
                    said = buf.decode(errors="replace").strip()
                    raise LinkError(f"bundled SITL exited with {rc}: {said}")
                buf += chunk
        finally:
            sel.close()
        return buf.split(b"\n", 1)[0].decode(errors="replace").strip()

    def _drain_stderr(self) -> None:
        # A full stderr pipe would block the child, so a small thread copies the rest of its
        # stderr to the log file (or /dev/null) until the child closes it.
        assert self.proc is not None and self.proc.stderr is not None
        sink = open(self.log_path, "ab") if self.log_path else open(os.devnull, "wb")
        src = self.proc.stderr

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
