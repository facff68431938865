"""Eq. (7) against hand-computed values."""

from __future__ import annotations

import pytest

from ferry_gcs.learning.reward import reward, tour_reward
from ferry_gcs.learning.trial import NodeReport, TourReport


def test_no_penalty_inside_d_max() -> None:
    # d = 90 ≤ d_max = 100: r = −(0 + 1·300 + 1·200) = −500.
    assert reward(90.0, [300.0, 200.0], 100.0) == -500.0


def test_cubic_overrun_penalty() -> None:
    # d − d_max = 3, ρ = 3: r = −(27 + 10) = −37; with ρ = 2: −(9 + 10) = −19.
    assert reward(103.0, [10.0], 100.0) == -37.0
    assert reward(103.0, [10.0], 100.0, rho=2.0) == -19.0


def test_energy_weights() -> None:
    # φ = (2, 0.5): r = −(2·10 + 0.5·40) = −40.
    assert reward(50.0, [10.0, 40.0], 100.0, phi=[2.0, 0.5]) == -40.0
    with pytest.raises(ValueError):
        reward(50.0, [10.0, 40.0], 100.0, phi=[1.0])


def test_continuous_at_d_max() -> None:
    eps = 1e-6
    at_d_max = reward(100.0, [5.0], 100.0)
    assert reward(100.0 + eps, [5.0], 100.0) == pytest.approx(at_d_max, abs=1e-12)


def test_tour_reward_reads_the_report() -> None:
    nodes = tuple(
        NodeReport(energy_j=e, delivered_bits=20.0, req_bits=20.0, eligibility=(0.0, 0.0))
        for e in (100.0, 50.0)
    )
    rep = TourReport(tour_id=1, length_m=102.0, duration_s=102.0, nodes=nodes, failsafe=True)
    # 2³ + 150 = 158.
    assert tour_reward(rep, 100.0) == -158.0
