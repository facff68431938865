"""Every malformed file in tests/data/bad_yaml fails through the real CLI with ONE clear line.

Each fixture's first line is ``# expect: FIELD: PROBLEM``: the stderr line must name the file,
then ``FIELD: ``, then contain ``PROBLEM``. Worlds also go through the simulator's own loader,
which must raise ``SimInputError`` with the same ``FILE: FIELD: problem`` text.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from ferry_gcs import cli as gcs_cli
from sitl_sim import SimInputError
from sitl_sim import cli as sitl_cli
from sitl_sim.worldfile import load_world

BAD = Path(__file__).resolve().parents[1] / "data" / "bad_yaml"
FILES = sorted(BAD.glob("*.yaml"))


def _expectation(path: Path) -> tuple[str, str]:
    first = path.read_text(encoding="utf-8").splitlines()[0]
    assert first.startswith("# expect: "), f"{path.name} lacks its '# expect:' line"
    field, _, problem = first.removeprefix("# expect: ").partition(": ")
    return field, problem


def test_there_are_enough_fixtures() -> None:
    assert len(FILES) >= 15
    assert {p.name.split("_")[0] for p in FILES} == {"mission", "world"}


@pytest.mark.parametrize("path", FILES, ids=[p.stem for p in FILES])
def test_validate_rejects_with_one_line(path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    field, problem = _expectation(path)
    assert gcs_cli.main(["validate", str(path)]) == 2
    out, err = capsys.readouterr()
    assert out == ""
    lines = err.splitlines()
    assert len(lines) == 1, err
    assert "Traceback" not in err
    head = f"ferry-gcs: error: {path}: {field}: "
    assert lines[0].startswith(head), lines[0]
    assert problem in lines[0][len(head) :], lines[0]


@pytest.mark.parametrize(
    "path", [p for p in FILES if p.name.startswith("world_")], ids=lambda p: p.stem
)
def test_simulator_rejects_it_too(path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    field, problem = _expectation(path)
    with pytest.raises(SimInputError) as info:
        load_world(path)
    message = str(info.value)
    assert "\n" not in message
    assert message.startswith(f"{path}: {field}: ") and problem in message
    # Only now through `ferry-sitl serve`: it loads the world before it opens any link, and the
    # loader was just seen to refuse this file, so serve cannot start serving.
    assert sitl_cli.main(["serve", str(path)]) == 2
    err = capsys.readouterr().err
    assert err == f"ferry-sitl: error: {message}\n"


def test_validate_reports_every_bad_file_and_still_passes_good_ones(
    capsys: pytest.CaptureFixture[str],
) -> None:
    good = BAD / "support" / "world.yaml"
    bad = [BAD / "mission_empty_tour.yaml", BAD / "world_zero_dipole.yaml"]
    assert gcs_cli.main(["validate", str(bad[0]), str(good), str(bad[1])]) == 2
    out, err = capsys.readouterr()
    assert out.splitlines() == [f"{good}: ok"]
    assert [line.split(": ")[2] for line in err.splitlines()] == [str(p) for p in bad]


def test_missing_file_is_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "nope.yaml"
    assert gcs_cli.main(["validate", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"{path}: (file): cannot read" in err


@pytest.mark.parametrize(
    ("argv", "expected"),
    [
        (["--seed", "-1"], "--seed: must be >= 0, got -1"),
        (["--seed", "1", "--out", "FILE"], ": --out: exists and is not a folder"),
    ],
)
def test_generate_bad_input_exits_2(
    argv: list[str], expected: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    a_file = tmp_path / "a_file"
    a_file.write_text("x")
    argv = [str(a_file) if a == "FILE" else a for a in argv]
    if "--out" not in argv:
        argv += ["--out", str(tmp_path / "out")]
    code = sitl_cli.main(["generate", "--preset", "single-node", *argv])
    err = capsys.readouterr().err
    assert code == 2
    assert err.count("\n") == 1 and expected in err and "Traceback" not in err
