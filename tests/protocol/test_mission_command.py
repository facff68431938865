"""``ferry-gcs mission upload|download|clear`` over UDP against the scripted vehicle."""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path

import pytest

from ferry_gcs.cli import main
from ferry_gcs.commands.mission import nominal_tour
from ferry_gcs.config import load_mission
from ferry_gcs.mavlink.codec import tour_to_items
from protocol.loopback_vehicle import LoopbackVehicle

pytestmark = pytest.mark.integration
ROOT = Path(__file__).resolve().parents[2]
MISSION = ROOT / "missions" / "five_node" / "mission.yaml"


@pytest.fixture
def vehicle() -> Iterator[LoopbackVehicle]:
    v = LoopbackVehicle(None, lifetime_s=30.0)
    v.start()
    yield v
    v.stop()


def _run(
    vehicle: LoopbackVehicle, capsys, *argv: str, as_json: bool = True
) -> tuple[int, str, str]:
    code = main(
        [
            "mission",
            *argv,
            str(MISSION),
            "--connect",
            f"udpout:127.0.0.1:{vehicle.port}",
            "--timeout",
            "5",
            *(["--json"] if as_json else []),
        ]
    )
    out = capsys.readouterr()
    return code, out.out, out.err


def test_upload_download_clear(vehicle: LoopbackVehicle, capsys) -> None:
    mission = load_mission(MISSION)
    want = tour_to_items(nominal_tour(mission))
    code, out, _ = _run(vehicle, capsys, "upload")
    assert code == 0
    info = json.loads(out)
    assert info["count"] == len(mission.nodes) + 3
    assert [(it.x, it.y) for it in vehicle.stored] == [(it.x, it.y) for it in want]
    order = mission.tour_order
    for k, (x, y) in enumerate(info["tour"]["waypoints_m"]):
        ax, ay = mission.nodes[order[k]].assumed_position_m
        assert abs(x - ax) < 0.01 and abs(y - ay) < 0.01

    code, out, _ = _run(vehicle, capsys, "download")
    assert code == 0 and json.loads(out)["tour"] == info["tour"]

    code, out, _ = _run(vehicle, capsys, "clear")
    assert code == 0 and json.loads(out)["count"] == 0 and vehicle.stored == []


def test_clear_says_it_cleared_and_nothing_that_reads_like_an_error(
    vehicle: LoopbackVehicle, capsys
) -> None:
    assert _run(vehicle, capsys, "upload")[0] == 0
    code, out, err = _run(vehicle, capsys, "clear", as_json=False)
    assert code == 0 and err == ""
    assert out == (
        f"cleared the mission on udpout:127.0.0.1:{vehicle.port}: the vehicle now holds 0 items\n"
    )


def test_bad_mission_file_exits_2_with_one_line(tmp_path: Path, capsys) -> None:
    bad = tmp_path / "mission.yaml"
    bad.write_text("version: 1\nname: x\n")
    code = main(
        ["mission", "upload", str(bad), "--connect", "udpin:127.0.0.1:0", "--timeout", "0.1"]
    )
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and str(bad) in err


def test_silent_vehicle_exits_1(capsys) -> None:
    code = main(
        ["mission", "download", str(MISSION), "--connect", "udpin:127.0.0.1:0", "--timeout", "0.3"]
    )
    err = capsys.readouterr().err
    assert code == 1 and "no HEARTBEAT from autopilot 1/1" in err


SINGLE = ROOT / "missions" / "single_node" / "mission.yaml"


@pytest.fixture(scope="module")
def learned_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("run") / "r"
    assert (
        main(
            [
                "run",
                str(SINGLE),
                "--algorithm",
                "pgrl",
                "--trials",
                "4",
                "--out",
                str(out),
                "--seed",
                "5",
                "--quiet",
            ]
        )
        == 0
    )
    return out


def test_upload_from_a_run_sends_the_learned_tour(
    vehicle: LoopbackVehicle, learned_run: Path, capsys
) -> None:
    capsys.readouterr()
    code = main(
        [
            "mission",
            "upload",
            str(SINGLE),
            "--from",
            str(learned_run),
            "--connect",
            f"udpout:127.0.0.1:{vehicle.port}",
            "--timeout",
            "5",
            "--json",
        ]
    )
    info = json.loads(capsys.readouterr().out)
    last = [json.loads(line) for line in (learned_run / "trials.jsonl").read_text().splitlines()]
    (want,) = last[-1]["theta_waypoints_after_m"]  # θ_w after the 4th trial (one epoch step)
    nominal = load_mission(SINGLE).nodes[0].assumed_position_m
    (got,) = info["tour"]["waypoints_m"]
    assert code == 0
    assert abs(got[0] - want[0]) < 0.01 and abs(got[1] - want[1]) < 0.01
    assert abs(got[0] - nominal[0]) + abs(got[1] - nominal[1]) > 0.1  # it did learn: not nominal


def test_from_needs_upload_and_the_run_s_mission(learned_run: Path, capsys) -> None:
    code = main(
        [
            "mission",
            "download",
            str(SINGLE),
            "--from",
            str(learned_run),
            "--connect",
            "udpin:127.0.0.1:0",
            "--timeout",
            "0.1",
        ]
    )
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "--from: only with upload" in err
    code = main(
        [
            "mission",
            "upload",
            str(MISSION),
            "--from",
            str(learned_run),
            "--connect",
            "udpin:127.0.0.1:0",
            "--timeout",
            "0.1",
        ]
    )
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "another mission" in err
