"""The bundled SITL's readiness: a child that exits, hangs idle or never gets ready is one clear
``LinkError`` naming what happened, and the child is gone afterwards (stopped by its PID)."""

from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest

from ferry_gcs.daemon import sitl_process
from ferry_gcs.daemon.sitl_process import BundledSitl
from ferry_gcs.errors import LinkError


class ScriptedSitl(BundledSitl):
    """A BundledSitl whose child is a given Python snippet instead of ``sitl_sim serve``."""

    def __init__(self, code: str) -> None:
        super().__init__(Path("unused.yaml"), port=9, seed=0)
        self.code = code

    @property
    def argv(self) -> list[str]:
        return [sys.executable, "-c", self.code]


def start_and_fail(sitl: ScriptedSitl, **kw: float) -> str:
    with pytest.raises(LinkError) as err:
        sitl.start(**kw)
    assert sitl.proc is None  # stopped, by its PID
    return str(err.value)


def test_a_child_that_exits_is_reported_with_its_words_and_code() -> None:
    code = "import sys; print('world.yaml: no such file', file=sys.stderr); sys.exit(2)"
    text = start_and_fail(ScriptedSitl(code))
    assert text == "bundled SITL exited with 2 before it was ready: world.yaml: no such file"


def test_an_idle_child_is_stuck_after_the_stall_time(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(sitl_process, "STALL_S", 1.0)
    text = start_and_fail(ScriptedSitl("import time; time.sleep(120)"))
    assert text.startswith("bundled SITL (pid ")
    assert "stuck: no CPU used for 1 s: no readiness line on its stderr (load average " in text
    assert text.endswith("it said: nothing")


def test_a_busy_child_gets_the_whole_bound_then_one_line() -> None:
    # Busy (using CPU) is progress, so only the bound ends the wait.
    code = "import sys; print('importing', end='', file=sys.stderr, flush=True)\nwhile True: pass"
    text = start_and_fail(ScriptedSitl(code), ready_timeout_s=1.0)
    assert "not ready within 1 s: no readiness line on its stderr" in text
    assert text.endswith("it said: importing")


def test_the_readiness_line_is_the_handshake() -> None:
    code = (
        "import sys, time\n"
        "print('a warning first', file=sys.stderr)\n"
        "print('ferry-sitl serve: listening on udpout:x', file=sys.stderr, flush=True)\n"
        "time.sleep(60)"
    )
    sitl = ScriptedSitl(code)
    sitl.start()
    assert sitl.ready_line == "ferry-sitl serve: listening on udpout:x"
    try:
        assert sitl.alive() and sitl.pid is not None and os.path.exists(f"/proc/{sitl.pid}")
    finally:
        assert sitl.stop() == -15  # SIGTERM by PID
    assert not sitl.alive()
