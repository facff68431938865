"""``ferry-gcs run --connect … --field-connect …``: the layout flown against a real autopilot.

Against our SITL: ``ferry-sitl serve --no-field`` (the autopilot alone, lock-step at ``--speedup
max``) behind a router (tests/daemon/udp_router.py, as MAVProxy ``--out`` routes), the GCS on
one of its ports, ``ferry-sitl field`` (the radio and the nodes) on the other, and the GCS's
second link to the field. The whole run goes through the split: mission and commands to the
autopilot, params and reports at the field. The Reference tour must be the one the simulator's
core flies for the same plan (``ferry-gcs tour``), within the field's degE7 rounding.
"""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

import pytest

from ferry_gcs.daemon.sitl_process import free_udp_port
from ferry_gcs.daemon.store import RunStore
from ferry_gcs.replay import replay_run
from tests.daemon.conftest import MISSION_PATH, WORLD_PATH, trial_time_s
from tests.daemon.udp_router import UdpRouter
from tests.patience import patience_s
from tests.sitl.conftest import start_sitl, stop

pytestmark = pytest.mark.integration

BIN = Path(sys.executable).parent
TRIALS = 3
ENERGY_REL_TOL = 2e-3
"""The field meters the pose from GLOBAL_POSITION_INT (degE7, mm): tests/sitl/test_field_mode."""
LENGTH_REL_TOL = 1e-3


def _core_reference() -> dict:
    out = subprocess.run(
        [str(BIN / "ferry-gcs"), "tour", str(WORLD_PATH), str(MISSION_PATH)]
        + ["--algorithm", "reference", "--seed", "1", "--json"],
        capture_output=True,
        text=True,
        timeout=120,
        check=True,
    ).stdout
    return json.loads(out)


def test_a_run_through_a_router_with_the_field_on_its_own_link(tmp_path: Path) -> None:
    ap_port, field_link = free_udp_port(), free_udp_port()
    procs: list[subprocess.Popen[str]] = []
    router = None
    try:
        started_s = time.monotonic()
        procs.append(
            start_sitl(
                ["serve", str(WORLD_PATH), "--no-field", "--speedup", "max"]
                + ["--seed", "1", "--link", f"udpin:127.0.0.1:{ap_port}"]
            )
        )
        startup_s = time.monotonic() - started_s
        router = UdpRouter(ap_port, 2, lifetime_s=patience_s(startup_s, times=20, plus_s=600))
        router.start()
        gcs_port, field_port = router.ports
        procs.append(
            start_sitl(
                ["field", str(WORLD_PATH), "--seed", "1"]
                + ["--autopilot", f"udpout:127.0.0.1:{field_port}"]
                + ["--link", f"udpin:127.0.0.1:{field_link}"]
            )
        )
        out = tmp_path / "run"
        run = subprocess.run(
            [str(BIN / "ferry-gcs"), "run", str(MISSION_PATH), "--algorithm", "pgrl"]
            + ["--trials", str(TRIALS), "--out", str(out), "--seed", "1", "--quiet"]
            + ["--connect", f"udpout:127.0.0.1:{gcs_port}"]
            + ["--field-connect", f"udpout:127.0.0.1:{field_link}"],
            capture_output=True,
            text=True,
            timeout=patience_s(startup_s, times=20, plus_s=300),
        )
        assert run.returncode == 0, run.stderr[-2000:]
        assert all(p.poll() is None for p in procs), "a SITL process died during the run"
    finally:
        codes = [stop(p) for p in procs]
        if router is not None:
            router.stop()
    assert codes == [0] * len(procs)  # SIGTERM: both exit cleanly

    store = RunStore(out)
    trials = store.trials()
    assert len(trials) == TRIALS and all(not t.report.aborted for t in trials)
    assert all(t.attempts == 1 for t in trials), [t.attempts for t in trials]
    assert router.relayed[0] > 0 and router.relayed[1] > 0
    # The reports came over the field link, the tour over the autopilot's.
    assert store.file("traffic-field.tlog").stat().st_size > 0
    reference = store.reference()
    assert reference is not None
    core = _core_reference()
    assert reference.length_m == pytest.approx(core["length_m"], rel=LENGTH_REL_TOL)
    assert reference.energy_j == pytest.approx(core["energy_j"], rel=ENERGY_REL_TOL)
    assert reference.d_max_m == pytest.approx(2 * reference.length_m)
    result = replay_run(store.path)
    assert result.ok and result.final_state_matches is True
    print(
        f"\nsplit layout: Reference {reference.length_m:.3f} m / {reference.energy_j:.2f} J "
        f"(core {core['length_m']:.3f} m / {core['energy_j']:.2f} J), {TRIALS} trials at "
        f"{trial_time_s(trials):.2f} s each, router {router.relayed}"
    )
