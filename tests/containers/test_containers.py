"""`make containers` for real: the image built with podman, the compose pair flown, torn down.

Runs docker/run-containers.sh once (module fixture) with the run folder in a temporary host
directory, then checks what it promises: exit 0, a complete run folder on the host that this
checkout's own `ferry-gcs replay` reproduces, an image with a non-root user, no pip or compiler
and no trace of the build's CA secret, and nothing left running. Marked `containers`: not in
`make test`; `make containers-test` runs it. Skipped where podman cannot run containers (not
installed, or not root and no password-less sudo). Its time is in the README.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

pytestmark = pytest.mark.containers

ROOT = Path(__file__).resolve().parents[2]
SCRIPT = ROOT / "docker" / "run-containers.sh"
IMAGE = "localhost/ferry:latest"
SUDO = [] if os.geteuid() == 0 else ["sudo", "-n"]
SIZE_LIMIT_MB = 400  # measured 363 MB on the local Debian base (README); numba would add ~150 MB


def _podman(*args: str, timeout: float = 120) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [*SUDO, "podman", *args], capture_output=True, text=True, timeout=timeout, check=False
    )


def _podman_usable() -> bool:
    if shutil.which("podman") is None:
        return False
    try:
        return _podman("info", timeout=60).returncode == 0
    except (OSError, subprocess.TimeoutExpired):
        return False


@pytest.fixture(scope="module")
def flown(tmp_path_factory: pytest.TempPathFactory) -> dict:
    if not _podman_usable():
        pytest.skip("podman cannot run here (not installed, or no root / password-less sudo)")
    runs = tmp_path_factory.mktemp("container-runs")
    env = {**os.environ, "FERRY_RUNS": str(runs)}
    volumes_before = set(_podman("volume", "ls", "--quiet").stdout.split())
    t0 = time.monotonic()
    proc = subprocess.run(
        [str(SCRIPT)], env=env, capture_output=True, text=True, timeout=3600, check=False
    )
    return {
        "proc": proc,
        "run": runs / "demo",
        "seconds": time.monotonic() - t0,
        "new_volumes": set(_podman("volume", "ls", "--quiet").stdout.split()) - volumes_before,
    }


def _trials_in_compose() -> int:
    spec = yaml.safe_load((ROOT / "docker" / "compose.yaml").read_text())
    cmd = spec["services"]["gcs"]["command"]
    return int(cmd[cmd.index("--trials") + 1])


def test_the_script_flies_the_pair_and_exits_0(flown: dict) -> None:
    proc = flown["proc"]
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "run-containers: ok:" in proc.stderr
    print(f"docker/run-containers.sh: {flown['seconds']:.0f} s", file=sys.stderr)


def test_the_run_folder_is_on_the_host_and_complete(flown: dict) -> None:
    run: Path = flown["run"]
    n = _trials_in_compose()
    assert json.loads((run / "seeds.json").read_text())["trials"] == n
    records = [json.loads(line) for line in (run / "trials.jsonl").read_text().splitlines()]
    assert [r["trial"] for r in records] == list(range(n))
    assert not any(r["report"]["aborted"] for r in records)
    for name in (
        "reference.json",
        "checkpoint.json",
        "metrics.csv",
        "traffic.tlog",
        "learning.png",
        "trajectory.png",
    ):
        assert (run / name).stat().st_size > 0, name
    # The host user owns the results again (the container wrote them as uid 1000).
    assert (run / "trials.jsonl").stat().st_uid == os.geteuid()


def test_the_learning_run_learned(flown: dict) -> None:
    # The transferred metapolicy's second half spends well under the Reference's energy
    # (README: ≈ 0.48 of it for the demo at seed 1), and no tour overruns d_max.
    lines = (flown["run"] / "trials.jsonl").read_text().splitlines()
    summaries = [json.loads(line)["summary"] for line in lines]
    late = summaries[len(summaries) // 2 :]
    ratio = sum(s["energy_ratio"] for s in late) / len(late)
    assert ratio < 0.7, ratio
    assert not any(s["overrun"] for s in summaries)


def test_this_checkout_replays_the_containers_run(flown: dict, tmp_path: Path) -> None:
    # The run was learned in the image; the host's code must reproduce every logged update.
    # The run's mission.yaml names the world by its path in the image: point it at this checkout.
    copy = tmp_path / "demo"
    shutil.copytree(flown["run"], copy)
    mission = copy / "mission.yaml"
    assert "/opt/ferry/missions/" in mission.read_text()
    mission.write_text(mission.read_text().replace("/opt/ferry/missions/", f"{ROOT}/missions/"))
    gcs = Path(sys.executable).parent / "ferry-gcs"
    proc = subprocess.run(
        [str(gcs), "replay", str(copy), "--no-plots"],
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "final agent state equals the checkpoint: True" in proc.stdout


def test_the_image_is_small_non_root_and_has_no_build_tools(flown: dict) -> None:
    assert flown["proc"].returncode == 0
    inspect = json.loads(_podman("image", "inspect", IMAGE).stdout)[0]
    assert inspect["Config"]["User"] == "ferry"
    size_mb = inspect["Size"] / 1e6
    assert size_mb < SIZE_LIMIT_MB, size_mb
    probe = _podman(
        "run",
        "--rm",
        "--network",
        "none",
        IMAGE,
        "sh",
        "-c",
        "id -u; for t in gcc cc pip pip3; do command -v $t; done;"
        " python -c 'import pip' 2>/dev/null && echo pip-module; true",
    )
    assert probe.returncode == 0, probe.stderr
    assert probe.stdout.split() == ["1000"], probe.stdout


def test_the_build_secret_left_no_trace(flown: dict) -> None:
    assert flown["proc"].returncode == 0
    history = _podman("history", "--no-trunc", "--format", "{{.CreatedBy}}", IMAGE)
    assert history.returncode == 0 and history.stdout.strip()
    for trace in ("secret", "PIP_CERT", "ca-certificates.crt", "/run/secrets"):
        assert trace not in history.stdout, trace
    env = json.loads(_podman("image", "inspect", IMAGE).stdout)[0]["Config"]["Env"]
    assert not [e for e in env if "CERT" in e or "SSL" in e], env
    probe = _podman("run", "--rm", "--network", "none", IMAGE, "ls", "-A", "/run/secrets")
    assert probe.stdout.strip() == "", probe.stdout


def test_nothing_is_left_running(flown: dict) -> None:
    assert flown["proc"].returncode == 0
    left = _podman(
        "ps", "-a", "--filter", "label=io.podman.compose.project=ferry", "--format", "{{.Names}}"
    )
    assert left.stdout.strip() == ""
    assert _podman("network", "exists", "ferry_ferrynet").returncode != 0
    assert flown["new_volumes"] == set()  # the sitl's anonymous /runs volume went with it
