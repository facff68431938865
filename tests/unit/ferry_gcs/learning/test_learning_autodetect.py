"""§V-E's score table case by case (docs/MODEL.md's π/4 / 3π/4 reading), τ and quality smoothing."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ferry_gcs.learning.learners.autodetect import (
    resolve_tau,
    run_quality,
    score,
    smooth_quality,
    unsigned_angle_rad,
)

PI = math.pi
TAU = 1000.0


@pytest.mark.parametrize(
    ("delta", "r_mu", "expected"),
    [
        # ∇ good (r_μ > τ): agreement is rewarded, opposition punished, near-orthogonal discarded.
        (0.0, 1500.0, 1),
        (PI / 4, 1500.0, 1),
        (PI / 2, 1500.0, None),
        (3 * PI / 4, 1500.0, -1),
        (PI, 1500.0, -1),
        # ∇ bad (r_μ < −τ): the other way round.
        (0.0, -1500.0, -1),
        (PI / 4, -1500.0, -1),
        (PI / 2, -1500.0, None),
        (3 * PI / 4, -1500.0, 1),
        (PI, -1500.0, 1),
        # |r_μ| ≤ τ: no score whatever the angle (the comparisons are strict).
        (0.0, 999.0, None),
        (PI, -999.0, None),
        (0.0, 1000.0, None),
        (PI, -1000.0, None),
        # Just inside the discarded band.
        (PI / 4 + 1e-9, 1500.0, None),
        (3 * PI / 4 - 1e-9, -1500.0, None),
    ],
)
def test_score_table(delta: float, r_mu: float, expected: int | None) -> None:
    assert score(delta, r_mu, TAU) == expected


def test_unsigned_angle() -> None:
    assert unsigned_angle_rad(np.array([1.0, 0.0]), np.array([2.0, 2.0])) == pytest.approx(PI / 4)
    assert unsigned_angle_rad(np.array([1.0, 0.0]), np.array([-3.0, 0.0])) == pytest.approx(PI)
    assert unsigned_angle_rad(np.array([0.0, 1.0]), np.array([0.0, 5.0])) == 0.0
    assert unsigned_angle_rad(np.array([0.0, 0.0]), np.array([1.0, 0.0])) is None


def test_quality_mean_and_smoothing() -> None:
    # Scores [1, 1, −1, 1]: q_run = 0.5; q = 0.9·0.2 + 0.1·0.5 = 0.23.
    assert run_quality([1, 1, -1, 1]) == 0.5
    assert run_quality([]) == 0.0
    assert smooth_quality(0.2, 0.5, 0.9) == pytest.approx(0.23, rel=1e-12)


def test_tau_absolute_or_relative() -> None:
    # 0.21 × 4700 = 987 (the paper's τ = 1000 on its single-node problems).
    assert resolve_tau(None, 0.21, 4700.0) == pytest.approx(987.0, rel=1e-12)
    assert resolve_tau(1000.0, 0.21, 38000.0) == 1000.0
