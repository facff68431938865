"""A vehicle that lies once per tour, over real UDP loopback: nothing it says wrong is learned.

``ferry-gcs run --connect`` (a subprocess, as an operator runs it) flies the shipped single-node
mission against the real ``ferry-sitl serve`` behind ``HostileProxy``, which tells one lie on
the first attempt of every tour (the Reference included): NaN / inf / negative / absurd values,
an earlier report relabelled and sent as the tour starts, a conflicting duplicate node record
followed, on the retry, by a bit-identical re-send of that first attempt, an INT32-typed param
echo, silence, a garbage flood; and (second test) a flood of well-formed frames, a blackout of
the whole vehicle and a node the mission does not have. The same mission through an honest
proxy is the yardstick:
every trial record (but wall times and attempt counts) is the same, no traceback is printed,
the run ends within its timeouts, and the run folder then resumes against an honest vehicle.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
import time
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import pytest

from ferry_gcs.daemon.session import RunOptions
from ferry_gcs.daemon.sitl_process import READY_TIMEOUT_S, free_udp_port
from ferry_gcs.daemon.store import RunStore
from ferry_gcs.daemon.tour_setup import REFERENCE_TOUR_ID
from ferry_gcs.mavlink.machine import Timeouts
from ferry_gcs.replay import replay_run
from tests.daemon.conftest import MISSION_PATH, WORLD_PATH, trial_time_s
from tests.daemon.hostile_proxy import HostileProxy
from tests.patience import patience_s
from tests.sitl.conftest import ROOT, stop

pytestmark = pytest.mark.integration

SEED = 3
SCRIPT = {
    (REFERENCE_TOUR_ID, 1): "absurd_length",
    (0, 1): "nan_energy",
    (1, 1): "relabel_early",
    (2, 1): "inf_length",
    (3, 1): "negative_energy",
    (4, 1): "conflicting_node",
    (4, 2): "replay_previous_attempt",
    (5, 1): "nan_eligibility",
    (6, 1): "int32_echo",
    (7, 1): "negative_duration",
    (8, 1): "silence",
    (9, 1): "garbage_flood",
}
TRIALS = 10
_GCS = {f.name: f.default for f in fields(RunOptions)}  # the defaults `run` flies with
FAULT_WAIT_S = (Timeouts().max_retries + 1) * _GCS["ack_timeout_s"] + _GCS["vehicle_return_s"]
"""The longest one faulty attempt may keep the GCS waiting by its own timeouts, which run by the
wall clock (not scaled by a busy machine): every re-send of one message unanswered, then the
wait for the vehicle to come back before the retry [s]."""


@dataclass(frozen=True)
class Flown:
    """One ``ferry-gcs run`` through the proxy: its exit code, stderr, the proxy, and the wall
    time from the SITL's start to the run's end [s]; ``ready_s``: the SITL's start-up [s]."""

    code: int
    err: str
    proxy: HostileProxy
    took_s: float
    ready_s: float


@dataclass(frozen=True)
class Yardstick:
    """The honest run, flown first on this machine: what the lying runs may take is scaled
    from it (``tests/patience.py``), their faults' own timeouts added."""

    out: Path
    ready_s: float
    """Its SITL's start-up [s]."""
    trial_s: float
    """Its wall time per trial [s]."""

    def bound_s(self, script: dict[tuple[int, int], str]) -> float:
        """The bound of a run that meets the lies of ``script`` (at most TRIALS + 1 tours): the
        patience for a start-up and for as many attempts at the honest run's pace, plus each
        fault's wall-clock wait. Each lie is one attempt more but the garbage (nothing to
        refuse)."""
        faults = sum(lie != "garbage_flood" for lie in script.values())
        fixed_s = patience_s(self.ready_s) + faults * FAULT_WAIT_S
        return patience_s(self.trial_s, times=TRIALS + 1 + faults, plus_s=fixed_s)


def _start_sitl(port: int, log_path: Path) -> tuple[subprocess.Popen[str], float]:
    # stderr to a file (a long run's warnings must not fill a pipe nobody reads); ready once
    # its one "listening" line is there, within the daemon's own bound for its bundled SITL.
    # Returns the process and how long it took to start (a yardstick of the machine now).
    with open(log_path, "w") as log:
        proc = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "sitl_sim",
                "serve",
                str(WORLD_PATH),
                "--link",
                f"udpout:127.0.0.1:{port}",
                "--speedup",
                "max",
                "--seed",
                str(SEED),
            ],
            cwd=ROOT,
            stderr=log,
            stdout=subprocess.DEVNULL,
            text=True,
        )
    start_s = time.monotonic()
    end_s = start_s + READY_TIMEOUT_S
    while "listening" not in log_path.read_text() and time.monotonic() < end_s:
        assert proc.poll() is None, log_path.read_text()
        time.sleep(0.05)
    assert "listening" in log_path.read_text(), f"SITL not ready in {READY_TIMEOUT_S:.0f} s"
    return proc, time.monotonic() - start_s


def _fly(
    out: Path,
    script: dict[tuple[int, int], str],
    *extra: str,
    bound_s: float | None,
    trials: int = TRIALS,
) -> Flown:
    """Fly ``trials`` tours; the run must end within ``bound_s``, or (None: the yardstick run
    itself) within the patience for its tours, a tour costing no more than the SITL's start-up
    just measured (an interpreter start with numpy and pymavlink; a tour here takes a fraction)."""
    gcs_port = free_udp_port()
    proxy = HostileProxy(gcs_port=gcs_port, script=script)
    proxy.start()
    start_s = time.monotonic()
    sitl, ready_s = _start_sitl(proxy.sitl_port, out.parent / f"{out.name}.sitl.log")
    if bound_s is None:
        bound_s = patience_s(ready_s, times=trials + 1)
    try:
        gcs = subprocess.run(
            [
                sys.executable,
                "-m",
                "ferry_gcs.cli",
                "run",
                str(MISSION_PATH),
                "--connect",
                f"udpin:127.0.0.1:{gcs_port}",
                "--algorithm",
                "pgrl",
                "--trials",
                str(trials),
                "--out",
                str(out),
                "--seed",
                str(SEED),
                "--quiet",
                *extra,
            ],
            capture_output=True,
            text=True,
            timeout=bound_s,
        )
    finally:
        stop(sitl)
        proxy.stop()
    return Flown(gcs.returncode, gcs.stderr, proxy, time.monotonic() - start_s, ready_s)


def _stable(rec: dict[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in rec.items() if k not in ("wall_s", "attempts")} | {
        "summary": {k: v for k, v in rec["summary"].items() if k != "attempts"}
    }


def _trials(out: Path) -> list[dict[str, Any]]:
    return [json.loads(line) for line in (out / "trials.jsonl").read_text().splitlines()]


def _numbers(x: Any) -> list[float]:
    if isinstance(x, float):
        return [x]
    if isinstance(x, dict):
        return [v for value in x.values() for v in _numbers(value)]
    if isinstance(x, list):
        return [v for value in x for v in _numbers(value)]
    return []


@pytest.fixture(scope="module")
def honest_run(tmp_path_factory: pytest.TempPathFactory) -> Yardstick:
    """The yardstick: the same mission, seed and trials through an honest proxy."""
    out = tmp_path_factory.mktemp("honest") / "run"
    flown = _fly(out, {}, bound_s=None)
    assert flown.code == 0, flown.err
    return Yardstick(out, flown.ready_s, trial_time_s(RunStore(out).trials()))


def test_no_lie_is_learned_and_the_run_resumes_honestly(
    tmp_path: Path, honest_run: Yardstick
) -> None:
    honest = _trials(honest_run.out)

    bound_s = honest_run.bound_s(SCRIPT)
    flown = _fly(tmp_path / "lied", SCRIPT, bound_s=bound_s)
    code, err, proxy = flown.code, flown.err, flown.proxy
    assert code == 0, err
    assert "Traceback" not in err
    assert flown.took_s < bound_s
    assert sorted(proxy.told) == sorted((*k, v) for k, v in SCRIPT.items())
    lied = _trials(tmp_path / "lied")
    assert [_stable(r) for r in lied] == [_stable(r) for r in honest]
    # Refused on attempt 1 and flown again: all but the garbage (nothing to refuse). The early
    # relabelled report is not assembled (it came before the flight), and the honest report
    # that follows it disagrees with it: a conflicting duplicate, refused. Tour 4's retry
    # ignores the bit-identical replay of its first attempt (another nonce).
    assert {r["trial"]: r["attempts"] for r in lied} == {
        0: 2,
        1: 2,
        2: 2,
        3: 2,
        4: 2,
        5: 2,
        6: 2,
        7: 2,
        8: 2,
        9: 1,
    }
    ref = json.loads((tmp_path / "lied" / "reference.json").read_text())
    honest_ref = json.loads((honest_run.out / "reference.json").read_text())
    assert ref["attempts"] == 2
    assert ref["d_max_m"] == honest_ref["d_max_m"] == 2 * ref["length_m"]
    assert all(
        math.isfinite(v) and abs(v) < 1e6
        for r in lied
        for v in _numbers(r["report"]) + _numbers(r["update"])
        if v is not None
    )
    faults = [
        json.loads(line) for line in (tmp_path / "lied" / "faults.jsonl").read_text().splitlines()
    ]
    why = {f["tour_id"]: f["reason"] for f in faults}
    assert "farther than the aircraft can fly" in why[REFERENCE_TOUR_ID]
    assert "node 0 energy_j nan is not a finite number" in why[0]
    assert "conflicting duplicate" in why[1]
    assert "length_m inf is not a finite number" in why[2]
    assert "energy_j" in why[3] and "is negative" in why[3]
    assert "conflicting duplicate" in why[4]
    assert "node 0 eligibility[0] nan is not a finite number" in why[5]
    assert "echoed with param_type 6, not REAL32 (9)" in why[6]
    assert "duration_s -1.0 is not positive" in why[7]
    assert "report of tour 8" in why[8]
    assert set(why) == {REFERENCE_TOUR_ID, 0, 1, 2, 3, 4, 5, 6, 7, 8}

    # The lied-to run folder resumes against an honest vehicle and replays exactly.
    resumed_run = _fly(
        tmp_path / "lied", {}, "--resume", bound_s=honest_run.bound_s({}), trials=TRIALS + 2
    )
    assert resumed_run.code == 0, resumed_run.err
    resumed = _trials(tmp_path / "lied")
    assert len(resumed) == TRIALS + 2
    assert replay_run(tmp_path / "lied").ok


FLOODS_AND_SILENCE = {
    (0, 1): "valid_flood",
    (1, 1): "blackout",
    (2, 1): "extra_node",
    (3, 1): "silence",
}


def test_floods_blackouts_and_wrong_node_sets_are_not_learned(
    tmp_path: Path, honest_run: Yardstick
) -> None:
    honest = _trials(honest_run.out)
    # A flood of well-formed frames (another system's HEARTBEATs, STATUSTEXTs, this tour's
    # records under other nonces) is ignored: nothing to refuse, the tour is learned at once.
    # A blackout longer than the heartbeat-loss limit, a node the mission does not have and a
    # report that never comes are faults: refused, logged, flown again.
    bound_s = honest_run.bound_s(FLOODS_AND_SILENCE)
    flown = _fly(tmp_path / "lied", FLOODS_AND_SILENCE, bound_s=bound_s)
    code, err, proxy = flown.code, flown.err, flown.proxy
    assert code == 0, err
    assert "Traceback" not in err
    assert flown.took_s < bound_s
    assert sorted(proxy.told) == sorted((*k, v) for k, v in FLOODS_AND_SILENCE.items())
    assert proxy.dropped > 0  # the blackout did silence the vehicle
    lied = _trials(tmp_path / "lied")
    assert [_stable(r) for r in lied] == [_stable(r) for r in honest]
    assert {r["trial"]: r["attempts"] for r in lied} == {t: 1 for t in range(TRIALS)} | {
        1: 2,
        2: 2,
        3: 2,
    }
    faults = [
        json.loads(line) for line in (tmp_path / "lied" / "faults.jsonl").read_text().splitlines()
    ]
    why = {f["tour_id"]: f["reason"] for f in faults}
    assert set(why) == {1, 2, 3}, why
    # The blackout begins as the tour starts: the start's own COMMAND_ACK may be the first
    # thing lost (then the start fails after its re-sends), else the follow misses HEARTBEATs.
    assert "HEARTBEAT" in why[1] or "no answer from 1/1" in why[1], why[1]
    assert "node" in why[2]
    assert "report of tour 3" in why[3]
    # And the run folder resumes against an honest vehicle and replays exactly.
    resumed = _fly(
        tmp_path / "lied", {}, "--resume", bound_s=honest_run.bound_s({}), trials=TRIALS + 1
    )
    assert resumed.code == 0, resumed.err
    assert len(_trials(tmp_path / "lied")) == TRIALS + 1
    assert replay_run(tmp_path / "lied").ok
