"""RunStore's background checkpoint write: frozen at the call, awaited by every other access."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from ferry_gcs.daemon.store import RunStore
from tests.daemon.sample_records import sample_checkpoint, sample_record


def test_background_checkpoint_is_frozen_at_the_call_and_read_back(tmp_path: Path) -> None:
    store = RunStore(tmp_path)
    state = {"theta": [1.5, -2.0]}
    store.write_checkpoint(sample_checkpoint(3, state), background=True)
    state["theta"].append(99.0)  # the agent moves on while the write is in flight
    assert store.checkpoint() == sample_checkpoint(3, {"theta": [1.5, -2.0]})
    assert not (tmp_path / "checkpoint.json.tmp").exists()


def test_appending_a_trial_waits_for_the_previous_checkpoint(tmp_path: Path) -> None:
    store = RunStore(tmp_path)
    for k in range(5):
        store.append_trial(sample_record(k))
        # Trial k is logged and checkpoint k (after trial k - 1) is already on disk: the log
        # never gets two trials ahead of the checkpoint.
        if k:
            assert json.loads((tmp_path / "checkpoint.json").read_text())["trials_done"] == k
        store.write_checkpoint(sample_checkpoint(k + 1), background=True)
    store.flush()
    assert json.loads((tmp_path / "checkpoint.json").read_text())["trials_done"] == 5
    assert [r.trial for r in store.trials()] == [0, 1, 2, 3, 4]


def test_a_failed_background_write_is_raised_by_the_next_access(tmp_path: Path) -> None:
    store = RunStore(tmp_path / "gone")  # no such folder: the write fails in the thread
    store.write_checkpoint(sample_checkpoint(1), background=True)
    with pytest.raises(FileNotFoundError):
        store.flush()
    store.flush()  # reported once; the store is usable again
