"""What ``ferry-gcs run`` writes: per-tour lines and no progress-bar frames when piped; on a
terminal, no bar drawn ahead of an error found before the first tour."""

from __future__ import annotations

import os
import pty
import re
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

pytestmark = pytest.mark.integration

ROOT = Path(__file__).resolve().parents[2]
MISSION = ROOT / "missions" / "single_node" / "mission.yaml"
WORLD = ROOT / "missions" / "single_node" / "world.yaml"
RUN_BOUND_S = 600.0
"""No hang: the whole two-tour run ends within this [s] (generous: the machine is shared)."""


def _gcs(*argv: str) -> list[str]:
    return [sys.executable, "-m", "ferry_gcs.cli", *argv]


def test_a_piped_run_prints_one_line_per_tour_and_no_bar(tmp_path: Path) -> None:
    run = tmp_path / "run"
    done = subprocess.run(
        _gcs("run", str(MISSION), "--algorithm", "pgrl", "--trials", "2", "--out", str(run)),
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=RUN_BOUND_S,
    )
    assert done.returncode == 0, done.stderr
    lines = done.stdout.splitlines()
    tours = [line for line in lines if line.startswith("tour ")]
    assert [t.split(":")[0] for t in tours] == ["tour    1/2", "tour    2/2"], done.stdout
    assert all(re.search(r"energy +\d+\.\d{3}x Ref \(session mean", t) for t in tours)
    assert lines[-1] == f"run folder: {run}"
    # No bar frames anywhere: tqdm redraws with carriage returns and shows "it/s"-style rates.
    assert "\r" not in done.stdout + done.stderr
    assert "tour/s" not in done.stderr and "0/2" not in done.stderr


@pytest.mark.parametrize(
    ("case", "expected"),
    [
        ("far", "origin: the vehicle's home"),
        ("connect", "--connect: 'bogus://x' is not a connection string"),
    ],
)
def test_an_error_before_the_first_tour_draws_no_bar_on_a_terminal(
    case: str, expected: str, tmp_path: Path
) -> None:
    data = yaml.safe_load(MISSION.read_text())
    data["origin"]["lat_deg"] += 1.35  # ~150 km from the bundled SITL's home: session start
    data["world"] = str(WORLD)
    far = tmp_path / "far.yaml"
    far.write_text(yaml.safe_dump(data))
    out = str(tmp_path / "run")
    argv = {
        "far": ["run", str(far), "--algorithm", "pgrl", "--trials", "3", "--out", out],
        "connect": [
            *("run", str(MISSION), "--algorithm", "pgrl", "--trials", "3", "--out", out),
            *("--connect", "bogus://x"),
        ],
    }[case]
    leader, follower = pty.openpty()  # stderr is a terminal, so a bar would be drawn on it
    try:
        proc = subprocess.Popen(_gcs(*argv), stdout=subprocess.DEVNULL, stderr=follower, cwd=ROOT)
        os.close(follower)
        follower = -1
        said = b""
        while True:
            try:
                chunk = os.read(leader, 4096)
            except OSError:  # EIO: the child closed the terminal
                break
            if not chunk:
                break
            said += chunk
        assert proc.wait(timeout=RUN_BOUND_S) == 2
    finally:
        os.close(leader)
        if follower >= 0:
            os.close(follower)
    text = said.decode(errors="replace")
    assert "tour/s" not in text and "%|" not in text, text  # no bar frame, even erased later
    lines = [line for line in text.replace("\r", "\n").splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("ferry-gcs: error: "), text
    assert expected in lines[0], text
