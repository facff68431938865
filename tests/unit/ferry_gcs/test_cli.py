"""The CLI as a newcomer meets it: global options after the subcommand, settings from the
environment, --log-file, one-line refusals with a hint (swapped arguments, incomplete node
lists, an existing generated folder, a bad --rescore before any replay)."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest
import yaml

from ferry_gcs.cli import build_parser, main
from ferry_gcs.daemon.flight import step
from ferry_gcs.errors import LinkError
from sitl_sim import cli as sitl_cli

ROOT = Path(__file__).resolve().parents[3]
SINGLE = ROOT / "missions" / "single_node"
FIVE = ROOT / "missions" / "five_node"


def _one_error_line(err: str) -> str:
    assert err.count("\n") == 1 and "Traceback" not in err, err
    return err.strip()


@pytest.mark.parametrize(
    "argv",
    [
        ["validate", "-v", str(SINGLE / "mission.yaml")],
        ["-v", "validate", str(SINGLE / "mission.yaml")],
        ["validate", str(SINGLE / "mission.yaml"), "-vv"],
    ],
)
def test_global_verbose_before_or_after_the_subcommand(
    argv: list[str], capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(argv) == 0
    assert capsys.readouterr().out == f"{SINGLE / 'mission.yaml'}: ok\n"


def test_verbose_counts_and_before_survives_after() -> None:
    assert build_parser({}).parse_args(["-vv", "validate", "f"]).verbose == 2
    assert build_parser({}).parse_args(["validate", "f", "-v"]).verbose == 1
    assert build_parser({}).parse_args(["validate", "f"]).verbose == 0


def test_options_from_the_environment_and_the_command_line_wins() -> None:
    env = {
        "FERRY_GCS_ALGORITHM": "pgrl",
        "FERRY_GCS_TRIALS": "7",
        "FERRY_GCS_OUT": "/tmp/r",
        "FERRY_GCS_QUIET": "yes",
        "FERRY_GCS_CONNECT": "udpin:0.0.0.0:14550",
        "FERRY_GCS_VERBOSE": "1",
        "FERRY_GCS_LOG_FILE": "/tmp/ferry.log",
    }
    args = build_parser(env).parse_args(["run", "m.yaml"])
    assert (args.algorithm, args.trials, args.out, args.quiet, args.connect) == (
        "pgrl",
        7,
        Path("/tmp/r"),
        True,
        "udpin:0.0.0.0:14550",
    )
    assert args.verbose == 1 and args.log_file == Path("/tmp/ferry.log")
    args = build_parser(env).parse_args(["run", "m.yaml", "--trials", "3", "-vv"])
    assert args.trials == 3 and args.verbose == 2


@pytest.mark.parametrize(
    ("env", "problem"),
    [
        ({"FERRY_GCS_TRIALS": "many"}, "FERRY_GCS_TRIALS='many': not a valid trials value"),
        ({"FERRY_GCS_QUIET": "maybe"}, "FERRY_GCS_QUIET='maybe': expected 1/0"),
        ({"FERRY_GCS_ALGORITHM": "magic"}, "FERRY_GCS_ALGORITHM='magic': choose from reference"),
    ],
)
def test_a_bad_environment_value_is_one_line_exit_2(
    env: dict[str, str],
    problem: str,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    for k, v in env.items():
        monkeypatch.setenv(k, v)
    code = main(
        ["run", "m.yaml", "--algorithm", "pgrl", "--trials", "2", "--out", "/tmp/x"]
        if "ALGORITHM" not in str(env)
        else ["run", "m.yaml", "--trials", "2", "--out", "/tmp/x"]
    )
    assert code == 2
    assert problem in _one_error_line(capsys.readouterr().err)


def test_log_file_gets_the_log_and_the_error(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    log = tmp_path / "gcs.log"
    bad = tmp_path / "mission.yaml"
    bad.write_text("version: 1\nname: x\n")
    assert (
        main(
            [
                "run",
                str(bad),
                "--algorithm",
                "pgrl",
                "--trials",
                "1",
                "--out",
                str(tmp_path / "run"),
                "--log-file",
                str(log),
            ]
        )
        == 2
    )
    err = _one_error_line(capsys.readouterr().err)
    text = log.read_text()
    assert err.removeprefix("ferry-gcs: error: ") in text and " ERROR ferry_gcs: " in text
    assert (
        main(
            [
                "validate",
                str(SINGLE / "mission.yaml"),
                "--log-file",
                str(tmp_path / "no" / "such" / "dir.log"),
            ]
        )
        == 2
    )
    assert "--log-file: cannot open" in _one_error_line(capsys.readouterr().err)


def test_tour_with_world_and_mission_swapped_says_so(capsys: pytest.CaptureFixture[str]) -> None:
    code = main(
        [
            "tour",
            str(SINGLE / "mission.yaml"),
            str(SINGLE / "world.yaml"),
            "--algorithm",
            "reference",
        ]
    )
    assert code == 2
    assert "the arguments are swapped (ferry-gcs tour WORLD MISSION)" in _one_error_line(
        capsys.readouterr().err
    )


def test_a_world_given_for_a_mission_and_back_gets_a_hint(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code = main(
        [
            "run",
            str(SINGLE / "world.yaml"),
            "--algorithm",
            "pgrl",
            "--trials",
            "1",
            "--out",
            str(tmp_path / "run"),
        ]
    )
    assert code == 2 and not (tmp_path / "run").exists()
    assert _one_error_line(capsys.readouterr().err).endswith(
        "(this is a world file, not a mission: arguments swapped?)"
    )
    assert sitl_cli.main(["serve", str(SINGLE / "mission.yaml")]) == 2
    assert _one_error_line(capsys.readouterr().err).endswith(
        "(this is a mission file, not a world: arguments swapped?)"
    )


def test_tour_and_validate_refuse_a_mission_missing_a_world_node(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    data = yaml.safe_load((FIVE / "mission.yaml").read_text())
    data["nodes"] = data["nodes"][:4]
    data["world"] = str(FIVE / "world.yaml")
    path = tmp_path / "mission.yaml"
    path.write_text(yaml.safe_dump(data))
    want = (
        f"{path}: nodes: the world's node 'n5' is not in the mission; list every node of the world"
    )
    assert main(["tour", str(FIVE / "world.yaml"), str(path), "--algorithm", "reference"]) == 2
    assert _one_error_line(capsys.readouterr().err) == f"ferry-gcs: error: {want}"
    assert main(["validate", str(path)]) == 2
    assert _one_error_line(capsys.readouterr().err) == f"ferry-gcs: error: {want}"


def test_generate_refuses_to_overwrite_without_force(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    argv = ["generate", "--preset", "single-node", "--seed", "4", "--out", str(tmp_path)]
    assert sitl_cli.main(argv) == 0
    (tmp_path / "mission.yaml").write_text("# edited by hand\n")
    capsys.readouterr()
    assert sitl_cli.main(argv) == 2
    err = _one_error_line(capsys.readouterr().err)
    assert f"{tmp_path / 'world.yaml'}: exists; not overwriting it (give --force" in err
    assert (tmp_path / "mission.yaml").read_text() == "# edited by hand\n"
    assert sitl_cli.main([*argv, "--force", "-v"]) == 0
    assert (tmp_path / "mission.yaml").read_text().startswith("# generated by: ferry-sitl")


def test_replay_checks_rescore_before_replaying(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # Not a run folder at all: a bad --rescore is still what is reported (nothing replayed).
    code = main(["replay", str(tmp_path), "--rescore", "dmax=3"])
    assert code == 2
    assert "--rescore: 'dmax=3': expected d_max=METRES or rho=NUMBER" in _one_error_line(
        capsys.readouterr().err
    )


def test_a_failing_step_is_named_once() -> None:
    def upload() -> None:
        # MissionRejected names its stage ("mission upload: count"), not the step itself
        raise LinkError("mission upload: count: MAV_MISSION_RESULT=1", step="mission upload: count")

    def params() -> None:
        raise LinkError("no PARAM_VALUE after 3 tries")

    with pytest.raises(LinkError) as exc:
        step("mission upload", upload)
    assert str(exc.value) == "mission upload: count: MAV_MISSION_RESULT=1"
    with pytest.raises(LinkError) as exc:
        step("node params", params)
    assert str(exc.value) == "node params: no PARAM_VALUE after 3 tries"


def test_shipped_folders_need_no_force(tmp_path: Path) -> None:
    # A fresh folder, or one holding other files, is written without --force.
    shutil.copy(SINGLE / "mission.yaml", tmp_path / "notes.yaml")
    assert (
        sitl_cli.main(["generate", "--preset", "five-node", "--seed", "1", "--out", str(tmp_path)])
        == 0
    )
