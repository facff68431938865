"""Without numba the lab says so once, with how to get the compiled kernel; FERRY_JIT=0 is a
choice and stays silent."""

from __future__ import annotations

import logging

import pytest

from ferry_gcs.experiments import runner
from sitl_sim.core import batch


@pytest.fixture
def no_numba(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(batch, "_compiled", None)  # what _compiled_module() keeps without numba
    monkeypatch.setattr(runner, "_KERNEL_WARNED", False)
    monkeypatch.delenv(batch.JIT_ENV, raising=False)


def test_missing_kernel_warns_once_with_the_install_line(
    no_numba: None, caplog: pytest.LogCaptureFixture
) -> None:
    with caplog.at_level(logging.WARNING, logger="ferry_gcs.experiments.runner"):
        assert runner.warn_if_no_kernel() is False
        assert runner.warn_if_no_kernel() is False
    (rec,) = caplog.records
    assert rec.getMessage() == runner.NO_KERNEL_WARNING
    assert "pip install 'ferry[fast]'" in rec.getMessage() and "50x slower" in rec.getMessage()


def test_ferry_jit_0_is_a_choice_and_silent(
    no_numba: None, monkeypatch: pytest.MonkeyPatch, caplog: pytest.LogCaptureFixture
) -> None:
    monkeypatch.setenv(batch.JIT_ENV, "0")
    with caplog.at_level(logging.WARNING):
        assert runner.warn_if_no_kernel() is False
    assert caplog.records == []


def test_with_the_kernel_nothing_is_said(
    caplog: pytest.LogCaptureFixture, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.delenv(batch.JIT_ENV, raising=False)
    if not batch.compiled_available():
        pytest.skip("numba not installed here")
    with caplog.at_level(logging.WARNING):
        assert runner.warn_if_no_kernel() is True
    assert caplog.records == []
