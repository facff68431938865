"""Every subcommand of ``ferry-gcs`` and ``ferry-sitl``, given a bad argument, answers with one
line on stderr and exit 2 — never a traceback, never a link opened or a folder written.

Run in-process through each CLI's ``main`` (a traceback would be an exception here); the
mission-origin checks (``validate --world`` offline, ``run`` against the bundled SITL's home)
use a copy of the shipped single-node mission moved 150 km north.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import pytest
import yaml

from ferry_gcs.cli import COMMANDS as GCS_COMMANDS
from ferry_gcs.cli import main as gcs_main
from sitl_sim.cli import COMMANDS as SITL_COMMANDS
from sitl_sim.cli import main as sitl_main

ROOT = Path(__file__).resolve().parents[1]
MISSION = ROOT / "missions" / "single_node" / "mission.yaml"
WORLD = ROOT / "missions" / "single_node" / "world.yaml"
ACCEPTED = "udpin:HOST:PORT, udpout:HOST:PORT"


def _far_mission(tmp_path: Path) -> Path:
    data = yaml.safe_load(MISSION.read_text())
    data["origin"]["lat_deg"] += 1.35  # ≈ 150 km north of the world (and the SITL's home)
    data["world"] = str(WORLD)
    path = tmp_path / "far.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def _run(
    main: Callable[[list[str]], int], argv: list[str], capsys: pytest.CaptureFixture[str]
) -> tuple[int, str]:
    try:
        code = main(argv)
    except SystemExit as exc:  # argparse
        code = int(exc.code or 0)
    return code, capsys.readouterr().err


RUN = ["run", str(MISSION), "--algorithm", "pgrl", "--trials", "1", "--quiet", "--out"]


def _cases(tmp: Path) -> list[tuple[str, Callable[[list[str]], int], list[str], str]]:
    run_out = str(tmp / "run")
    return [
        (
            "gcs run bad scheme",
            gcs_main,
            [*RUN, run_out, "--connect", "bogus://x"],
            f"--connect: 'bogus://x' is not a connection string (expected {ACCEPTED}",
        ),
        (
            "gcs run no port",
            gcs_main,
            [*RUN, run_out, "--connect", "udp:bogus"],
            "--connect: 'udp:bogus': expected udp:HOST:PORT",
        ),
        (
            "gcs run port range",
            gcs_main,
            [*RUN, run_out, "--connect", "udpin:127.0.0.1:99999"],
            "--connect: 'udpin:127.0.0.1:99999': port 99999 is outside 0..65535",
        ),
        (
            "gcs run no device",
            gcs_main,
            [*RUN, run_out, "--connect", "/dev/ttyFERRYNONE0"],
            "--connect: '/dev/ttyFERRYNONE0': no such serial device /dev/ttyFERRYNONE0",
        ),
        (
            "gcs run field link",
            gcs_main,
            [*RUN, run_out, "--connect", "udpin:127.0.0.1:0", "--field-connect", "udpout:x"],
            "--field-connect: 'udpout:x': expected udpout:HOST:PORT",
        ),
        (
            "gcs run missing mission",
            gcs_main,
            [
                "run",
                str(tmp / "none.yaml"),
                "--algorithm",
                "pgrl",
                "--trials",
                "1",
                "--quiet",
                "--out",
                run_out,
            ],
            "none.yaml",
        ),
        (
            "gcs mission bad link",
            gcs_main,
            ["mission", "download", str(MISSION), "--connect", "tcp:127.0.0.1:port"],
            "'tcp:127.0.0.1:port': port 'port' is not a number",
        ),
        (
            "gcs mission upload port range",
            gcs_main,
            ["mission", "upload", str(MISSION), "--connect", "udpin:127.0.0.1:99999"],
            "port 99999 is outside 0..65535",
        ),
        (
            "gcs mission clear bad timeout",
            gcs_main,
            ["mission", "clear", str(MISSION), "--connect", "udpin:127.0.0.1:0", "--timeout", "-1"],
            "--timeout: expected a positive time, got -1.0",
        ),
        (
            "gcs mission download --from",
            gcs_main,
            ["mission", "download", str(MISSION), "--from", str(tmp)],
            "--from: only with upload, not download",
        ),
        (
            "gcs demo bad forward",
            gcs_main,
            ["demo", "--out", str(tmp / "demo"), "--forward", "bogus://x", "--quiet"],
            f"--forward: 'bogus://x' is not a connection string (expected {ACCEPTED}",
        ),
        (
            "gcs run bad forward",
            gcs_main,
            [*RUN, run_out, "--forward", "udpout:127.0.0.1"],
            "--forward: 'udpout:127.0.0.1': expected udpout:HOST:PORT",
        ),
        (
            "gcs run no trials",
            gcs_main,
            ["run", str(MISSION), "--algorithm", "pgrl", "--trials", "0", "--out", run_out],
            "--trials: expected a positive count, got 0",
        ),
        ("gcs log no run", gcs_main, ["log", str(tmp / "norun")], "no autopilot traffic logged"),
        ("gcs replay no run", gcs_main, ["replay", str(tmp / "norun")], "norun"),
        (
            "gcs export into a missing dir",
            gcs_main,
            ["export", str(tmp / "norun"), "--format", "wpl", "--out", str(tmp / "no" / "t.wpl")],
            f"--out {tmp / 'no' / 't.wpl'}: directory {tmp / 'no'} does not exist",
        ),
        (
            "gcs export onto a dir",
            gcs_main,
            ["export", str(tmp / "norun"), "--format", "plan", "--out", str(tmp)],
            f"--out {tmp}: is a directory; give the file to write",
        ),
        (
            "gcs validate far origin",
            gcs_main,
            ["validate", str(tmp / "far.yaml"), "--world", str(WORLD)],
            "origin: the world's origin",
        ),
        (
            "gcs tour missing world",
            gcs_main,
            ["tour", str(tmp / "w.yaml"), str(MISSION), "--algorithm", "reference"],
            "w.yaml",
        ),
        (
            "gcs experiment bad cluster",
            gcs_main,
            [
                "experiment",
                "single-node",
                "--experiments",
                "1",
                "--runs",
                "1",
                "--trials",
                "1",
                "--seed",
                "1",
                "--out",
                str(tmp / "lab"),
                "--cluster",
                "bogus",
            ],
            "--cluster: 'bogus': expected local:N (N workers here) or a scheduler address",
        ),
        (
            "gcs experiment cluster zero",
            gcs_main,
            [
                "experiment",
                "single-node",
                "--experiments",
                "1",
                "--runs",
                "1",
                "--trials",
                "1",
                "--seed",
                "1",
                "--out",
                str(tmp / "lab"),
                "--cluster",
                "local:0",
            ],
            "--cluster: 'local:0': expected local:N with N ≥ 1 workers",
        ),
        (
            "sitl serve bad link",
            sitl_main,
            ["serve", str(WORLD), "--link", "udpout:127.0.0.1"],
            "connection 'udpout:127.0.0.1': expected udpout:HOST:PORT",
        ),
        (
            "sitl serve no device",
            sitl_main,
            ["serve", str(WORLD), "--link", "/dev/ttyFERRYNONE0"],
            "no such serial device /dev/ttyFERRYNONE0",
        ),
        ("sitl serve missing world", sitl_main, ["serve", str(tmp / "w.yaml")], "w.yaml"),
        (
            "sitl serve narrow loiter",
            sitl_main,
            ["serve", str(WORLD), "--no-field", "--loiter-widen", "0.5"],
            "--loiter-widen: must be in [1, 10), got 0.5",
        ),
        (
            "sitl field bad autopilot",
            sitl_main,
            ["field", str(WORLD), "--autopilot", "udp:nowhere"],
            "connection 'udp:nowhere': expected udp:HOST:PORT",
        ),
        (
            "sitl serve zero speedup",
            sitl_main,
            ["serve", str(WORLD), "--speedup", "0"],
            "--speedup: expected a positive number or 'max', got '0'",
        ),
        (
            "sitl serve loss",
            sitl_main,
            ["serve", str(WORLD), "--loss", "2"],
            "--loss: must be in [0, 1), got 2.0",
        ),
        (
            "sitl field baud",
            sitl_main,
            ["field", str(WORLD), "--autopilot", "udpin:127.0.0.1:0", "--baud", "0"],
            "--baud: must be a positive rate, got 0",
        ),
        (
            "sitl field missing world",
            sitl_main,
            ["field", str(tmp / "w.yaml"), "--autopilot", "udpin:127.0.0.1:0"],
            "w.yaml",
        ),
        (
            "sitl generate negative seed",
            sitl_main,
            ["generate", "--preset", "single-node", "--seed", "-1", "--out", str(tmp / "g")],
            "--seed: must be >= 0, got -1",
        ),
        (
            "gcs tour negative seed",
            gcs_main,
            ["tour", str(WORLD), str(MISSION), "--algorithm", "reference", "--seed", "-3"],
            "--seed: must be >= 0, got -3",
        ),
        (
            "gcs experiment no experiments",
            gcs_main,
            [
                "experiment",
                "single-node",
                "--experiments",
                "0",
                "--runs",
                "1",
                "--trials",
                "1",
                "--out",
                str(tmp / "lab"),
            ],
            "--experiments: must be ≥ 1, got 0",
        ),
        (
            "sitl generate onto a file",
            sitl_main,
            ["generate", "--preset", "single-node", "--seed", "1", "--out", str(MISSION)],
            str(MISSION),
        ),
    ]


def test_every_subcommand_answers_a_bad_argument_with_one_line_and_exit_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    _far_mission(tmp_path)
    failures = []
    for name, main, argv, expected in _cases(tmp_path):
        code, err = _run(main, argv, capsys)
        lines = err.strip().splitlines()
        if code != 2 or len(lines) != 1 or expected not in lines[0] or "Traceback" in err:
            failures.append(f"{name}: exit {code}, stderr {err!r}")
    assert not failures, "\n".join(failures)
    assert not (tmp_path / "run").exists()  # a bad link string opens nothing, writes nothing
    assert not (tmp_path / "demo").exists() and not (tmp_path / "g").exists()
    # Every subcommand of both CLIs is driven at least once.
    driven = {(main, argv[0]) for _, main, argv, _ in _cases(tmp_path)}
    assert {c for m, c in driven if m is gcs_main} == set(GCS_COMMANDS)
    assert {c for m, c in driven if m is sitl_main} == set(SITL_COMMANDS)


def test_a_mission_far_from_the_vehicles_home_stops_at_session_start(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    far = _far_mission(tmp_path)
    code, err = _run(
        gcs_main,
        [
            "run",
            str(far),
            "--algorithm",
            "pgrl",
            "--trials",
            "1",
            "--out",
            str(tmp_path / "run"),
            "--quiet",
        ],
        capsys,
    )
    line = err.strip().splitlines()[-1]
    assert code == 2, err
    # 1.35° of latitude: 149.9-150.0 km (the home's degE7 rounding decides the last digit).
    assert re.match(
        rf"ferry-gcs: error: {re.escape(str(far))}: origin: the vehicle's home "
        r"\(40\.130000, -105\.240000\) is 1(49\.9|50\.0) km from the mission's "
        r"origin \(41\.480000, -105\.240000\); at most 2\.0 km is flown",
        line,
    ), line
    assert "Traceback" not in err
    assert not (tmp_path / "run" / "trials.jsonl").exists()


def _with_reader_gone(argv: list[str], tmp_path: Path) -> subprocess.CompletedProcess[str]:
    # stdout is a pipe whose reader has already gone (``| head`` after its first line): every
    # write fails with EPIPE, deterministically.
    read_end, write_end = os.pipe()
    os.close(read_end)
    try:
        return subprocess.run(
            [sys.executable, "-m", *argv],
            stdout=write_end,
            stderr=subprocess.PIPE,
            text=True,
            cwd=tmp_path,
            timeout=600,
        )
    finally:
        os.close(write_end)


@pytest.mark.parametrize(
    ("argv", "code"),
    [
        (["sitl_sim", "generate", "--preset", "five-node", "--seed", "1", "--out", "g"], 141),
        (["ferry_gcs.cli", "validate", str(MISSION), str(WORLD)], 141),
        # argparse itself ignores a failed write of the help text: exit 0, as quietly.
        (["sitl_sim", "--help"], 0),
        (["ferry_gcs.cli", "run", "--help"], 0),
    ],
)
def test_a_reader_that_goes_away_ends_the_cli_quietly(
    argv: list[str], code: int, tmp_path: Path
) -> None:
    done = _with_reader_gone(argv, tmp_path)
    assert (done.returncode, done.stderr) == (code, "")  # 141 = 128 + SIGPIPE, as a Unix tool
