"""Run folder: fsync'd JSON lines, torn tails, atomic checkpoints, refusal to overwrite a run."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from ferry_gcs.config import MissionSpec
from ferry_gcs.daemon.store import RunStore, atomic_write_text, read_trials
from ferry_gcs.errors import ConfigError
from tests.daemon.sample_records import sample_record


def _store(tmp_path: Path, mission: MissionSpec) -> RunStore:
    store = RunStore(tmp_path / "run")
    store.create(
        mission=mission,
        command=["ferry-gcs", "run", "m y.yaml"],
        seeds={"gcs": 7, "sitl": 7, "algorithm": "pgrl"},
    )
    return store


def test_create_writes_the_folder_and_refuses_a_second_run(
    tmp_path: Path, mission: MissionSpec
) -> None:
    store = _store(tmp_path, mission)
    assert store.seeds() == {"gcs": 7, "sitl": 7, "algorithm": "pgrl"}
    # shlex quoting keeps the command re-runnable.
    assert store.file("command.txt").read_text() == "ferry-gcs run 'm y.yaml'\n"
    assert "single" in store.file("mission.yaml").read_text()
    with pytest.raises(ConfigError, match="already holds a run"):
        store.create(mission=mission, command=["x"], seeds={"gcs": 1})


def test_trials_round_trip_floats_exactly(tmp_path: Path, mission: MissionSpec) -> None:
    store = _store(tmp_path, mission)
    recs = [
        sample_record(0, length_m=0.1 + 0.2, rt_db=float("-inf")),
        sample_record(1, length_m=1 / 3),
    ]
    for r in recs:
        store.append_trial(r)
    back = store.trials()
    assert back[0].report.length_m == 0.1 + 0.2 and back[1].report.length_m == 1 / 3
    assert back[0].proposal.power[0].rt_db == float("-inf")
    assert [r.to_dict() for r in back[1:]] == [r.to_dict() for r in recs[1:]]  # NaN-free one


def test_torn_last_line_is_dropped_and_cut_on_resume(tmp_path: Path, mission: MissionSpec) -> None:
    store = _store(tmp_path, mission)
    store.append_trial(sample_record(0))
    good_size = store.file("trials.jsonl").stat().st_size
    with open(store.file("trials.jsonl"), "a") as fh:
        fh.write('{"trial": 1, "x": 1.')  # a SIGKILL inside write()
    assert [r.trial for r in read_trials(store.file("trials.jsonl"))] == [0]
    point = store.resume(command=["ferry-gcs", "run", "--resume"])
    assert [r.trial for r in point.trials] == [0]
    assert store.file("trials.jsonl").stat().st_size == good_size
    assert store.file("command.txt").read_text().count("\n") == 2


def test_a_bad_line_in_the_middle_is_corruption(tmp_path: Path, mission: MissionSpec) -> None:
    store = _store(tmp_path, mission)
    good = json.dumps(sample_record(0).to_dict())
    store.file("trials.jsonl").write_text(f"{good}\nnot json\n{good}\n")
    with pytest.raises(ConfigError, match="line 2"):
        store.trials()


def test_a_complete_line_that_is_no_trial_record_is_corruption(
    tmp_path: Path, mission: MissionSpec
) -> None:
    store = _store(tmp_path, mission)
    good = sample_record(0).to_dict()
    bad = {k: v for k, v in good.items() if k != "summary"}
    store.file("trials.jsonl").write_text(f"{json.dumps(good)}\n{json.dumps(bad)}\n")
    with pytest.raises(
        ConfigError, match=r"trials.jsonl: line 2: not a trial record \(no 'summary'\)"
    ):
        store.trials()


def test_atomic_write_replaces_and_leaves_no_tmp(tmp_path: Path) -> None:
    path = tmp_path / "checkpoint.json"
    atomic_write_text(path, json.dumps({"n": 1}))
    atomic_write_text(path, json.dumps({"n": 2}))
    assert json.loads(path.read_text()) == {"n": 2}
    assert sorted(p.name for p in tmp_path.iterdir()) == ["checkpoint.json"]


def test_resume_needs_a_run_folder(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="not a run folder"):
        RunStore(tmp_path / "nothing").resume(command=["x"])
