"""``ferry-gcs run`` over real UDP on 127.0.0.1 against the bundled ``ferry-sitl serve``.

Every SITL process is started by the code under test or by the test and stopped by its PID;
every wait is bounded. One clean 12-tour run (module fixture) is the yardstick the fault runs
(packet loss, SITL crash, GCS SIGKILLs) must reproduce: the SITL draws from (seed, TOUR_ID) and
the agent's rng state is in the checkpoint, so the learning must come out identical.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from ferry_gcs.cli import main as gcs_main
from ferry_gcs.config import MissionSpec
from ferry_gcs.daemon.records import TrialRecord
from ferry_gcs.daemon.session import RunOptions, run_session
from ferry_gcs.daemon.sitl_process import BundledSitl, free_udp_port
from ferry_gcs.daemon.store import RunStore
from ferry_gcs.errors import LinkTimeout
from ferry_gcs.mavlink.params import as_real32
from ferry_gcs.mavlink.tlog import read_tlog
from ferry_gcs.replay import replay_run
from sitl_sim.core.spec import World
from tests.daemon.conftest import MISSION_PATH, WORLD_PATH, trial_time_s
from tests.daemon.lab_epoch import assert_same_first_epoch, lab_first_epoch
from tests.patience import patience_s

pytestmark = pytest.mark.integration

SEED = 3
BIN = Path(sys.executable).parent


def _stable(rec: TrialRecord) -> dict[str, Any]:
    return {
        k: v
        for k, v in rec.to_dict().items()
        if k not in ("wall_s", "attempts", "summary", "ended_by")
    }


@pytest.fixture(scope="module")
def baseline(tmp_path_factory: pytest.TempPathFactory) -> RunStore:
    out = tmp_path_factory.mktemp("e2e") / "run"
    rc = gcs_main(
        [
            "run",
            str(MISSION_PATH),
            "--algorithm",
            "pgrl",
            "--trials",
            "12",
            "--out",
            str(out),
            "--seed",
            str(SEED),
            "--quiet",
        ]
    )
    assert rc == 0
    return RunStore(out)


def test_twelve_tours_logged_replayed_and_tlog_readable(baseline: RunStore) -> None:
    trials = baseline.trials()
    assert len(trials) == 12 and all(not t.report.aborted for t in trials)
    # The nodes echo every param as REAL32: confirmed values are the float32 of what was sent.
    assert all(
        t.pushed.nodes["25"] == {k: as_real32(v) for k, v in t.setup["node_params"]["25"].items()}
        for t in trials
    )
    result = replay_run(baseline.path)
    assert result.ok and result.final_state_matches is True
    assert len(baseline.file("metrics.csv").read_text().splitlines()) == 13
    assert baseline.file("learning.png").stat().st_size > 0
    assert baseline.file("trajectory.png").stat().st_size > 0
    assert not baseline.file("sitl.pid").exists()
    dump = subprocess.run(
        [str(BIN / "mavlogdump.py"), str(baseline.file("traffic.tlog"))],
        capture_output=True,
        text=True,
        timeout=60,
        check=True,
    ).stdout
    # Both directions: what the GCS sent (PARAM_SET, MISSION_ITEM_INT) and received.
    for name in (
        "PARAM_SET",
        "PARAM_VALUE",
        "MISSION_ITEM_INT",
        "MISSION_REQUEST_INT",
        "MISSION_ITEM_REACHED",
        "HEARTBEAT",
    ):
        assert name in dump, name


def test_daemon_learns_what_the_lab_learns(
    baseline: RunStore, mission: MissionSpec, world: World
) -> None:
    _, update = lab_first_epoch(mission, world, SEED)
    assert_same_first_epoch(baseline.trials()[3].update, update)


def _message_s(baseline: RunStore) -> float:
    """The baseline's wall time per message the GCS sent [s] (its trials' span over the
    messages in its tlog): a round trip's yardstick on this machine now."""
    sent = sum(r.sent for r in read_tlog(baseline.file("traffic.tlog")))
    trials = baseline.trials()
    return trial_time_s(trials) * len(trials) / sent


def test_packet_loss_gives_the_same_learning(baseline: RunStore, tmp_path: Path) -> None:
    out = tmp_path / "lossy"
    # Re-sent quickly under 20 % loss, yet never before a busy machine could have answered.
    ack_s = max(0.1, patience_s(_message_s(baseline)))
    rc = gcs_main(
        [
            "run",
            str(MISSION_PATH),
            "--algorithm",
            "pgrl",
            "--trials",
            "4",
            "--out",
            str(out),
            "--seed",
            str(SEED),
            "--quiet",
            "--sitl-arg=--loss=0.2",
            "--ack-timeout-s",
            f"{ack_s:.3f}",
        ]
    )
    assert rc == 0
    lossy = RunStore(out).trials()
    assert [_stable(r) for r in lossy] == [_stable(r) for r in baseline.trials()[:4]]


def test_sitl_killed_mid_tour_is_retried(baseline: RunStore, tmp_path: Path) -> None:
    box: dict[str, Any] = {}
    faults: list[threading.Thread] = []
    done = threading.Event()

    def crash_and_restart() -> None:
        # At --speedup 100 the tour flies for ≈ 0.6 s wall after a few ms of params and upload,
        # so a kill 0.2 s into the attempt lands mid-flight however fast the GCS has become.
        time.sleep(0.2)
        box["sitl"].kill()
        time.sleep(3.5)  # longer than the 3 s heartbeat-loss limit: the GCS must notice
        box["sitl"].start()
        # PR_SET_PDEATHSIG fires when the forking THREAD exits: stay until the run is over.
        done.wait(timeout=60)

    def before_attempt(tour_id: int, attempt: int) -> None:
        if (tour_id, attempt) == (2, 1):
            faults.append(threading.Thread(target=crash_and_restart, daemon=True))
            faults[-1].start()

    opts = RunOptions(
        mission_path=MISSION_PATH,
        out=tmp_path / "crash",
        algorithm="pgrl",
        trials=4,
        seed=SEED,
        sitl_args=("--speedup", "100"),
    )
    try:
        outcome = run_session(
            opts, before_attempt=before_attempt, on_sitl=lambda s: box.__setitem__("sitl", s)
        )
    finally:
        done.set()
    for t in faults:
        t.join(timeout=10)
    assert [r.attempts for r in outcome.trials][2] >= 2
    assert [_stable(r) for r in outcome.trials] == [_stable(r) for r in baseline.trials()[:4]]


def _gcs(out: Path, *extra: str) -> subprocess.Popen[bytes]:
    return subprocess.Popen(
        [
            sys.executable,
            "-m",
            "ferry_gcs.cli",
            "run",
            str(MISSION_PATH),
            "--algorithm",
            "pgrl",
            "--trials",
            "12",
            "--out",
            str(out),
            "--seed",
            str(SEED),
            "--quiet",
            *extra,
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
    )


def _reap_sitl(out: Path) -> None:
    """After a GCS SIGKILL its SITL dies with it (PDEATHSIG); kill it by PID if it did not."""
    pid_file = out / "sitl.pid"
    if not pid_file.exists():
        return
    pid = int(pid_file.read_text())
    for _ in range(30):
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            return
        time.sleep(0.1)
    os.kill(pid, signal.SIGKILL)
    pytest.fail(f"bundled SITL {pid} outlived its SIGKILLed GCS")


def _logged(out: Path) -> int:
    path = out / "trials.jsonl"
    return path.read_bytes().count(b"\n") if path.exists() else 0


def _wait_bound_s(baseline: RunStore, n: int) -> float:
    """How long n trials may take here: 30 s of start-up plus the patience for n of the
    baseline's trials (the same machine, just before): a busy machine stretches both alike."""
    return patience_s(trial_time_s(baseline.trials()), times=n, plus_s=30.0)


def test_gcs_sigkilled_three_times_resumes_to_the_same_state(
    baseline: RunStore, tmp_path: Path
) -> None:
    out = tmp_path / "killed"
    rng = np.random.default_rng(11)
    # Three seeded moments spread over the run: once trial n is logged, wait 0-0.15 s more
    # (at ≈ 5 tours/s that is at most one more tour, so every kill lands before the run ends).
    after = sorted(rng.choice(np.arange(1, 9), size=3, replace=False).tolist())
    extra_s = rng.uniform(0.0, 0.15, size=3)
    seen = []
    for k, (n, wait_s) in enumerate(zip(after, extra_s, strict=True)):
        proc = _gcs(out, *(["--resume"] if k else []))
        try:
            deadline_s = time.monotonic() + _wait_bound_s(baseline, n)
            while _logged(out) < n and proc.poll() is None and time.monotonic() < deadline_s:
                time.sleep(0.02)
            time.sleep(wait_s)
            proc.send_signal(signal.SIGKILL)
        finally:
            proc.wait(timeout=10)
            _reap_sitl(out)
        seen.append(_logged(out))
    assert seen == sorted(seen) and 0 < seen[0] and seen[-1] < 12, seen
    proc = _gcs(out, "--resume")
    try:
        _, err = proc.communicate(timeout=_wait_bound_s(baseline, 12) + 30.0)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, err.decode()
    resumed = RunStore(out)
    assert [_stable(r) for r in resumed.trials()] == [_stable(r) for r in baseline.trials()]
    assert resumed.read_json("checkpoint.json") == baseline.read_json("checkpoint.json")


def test_unsigned_vehicle_refused_when_signing_is_on(tmp_path: Path) -> None:
    key = tmp_path / "key.hex"
    key.write_text("ab" * 32 + "\n")
    port = free_udp_port()
    sitl = BundledSitl(WORLD_PATH, port=port, seed=SEED)  # no key: signs nothing
    opts = RunOptions(
        mission_path=MISSION_PATH,
        out=tmp_path / "signed",
        algorithm="pgrl",
        trials=1,
        seed=SEED,
        connect=f"udpin:127.0.0.1:{port}",
        signing_key_file=key,
        connect_timeout_s=3.0,
    )
    try:
        sitl.start()
        with pytest.raises(LinkTimeout, match="no HEARTBEAT"):
            run_session(opts)
    finally:
        sitl.stop()
    ok = RunOptions(
        mission_path=MISSION_PATH,
        out=tmp_path / "signed-ok",
        algorithm="pgrl",
        trials=1,
        seed=SEED,
        signing_key_file=key,
    )
    assert len(run_session(ok).trials) == 1
