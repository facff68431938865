"""fly_tours against the scalar oracle (core_oracle.py) over many random problems and modes."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from core_oracle import fly_scalar
from core_problems import five_node, mixed_worlds, plan, single_node

from sitl_sim.core import RadioSpec, fly_tours


def _compare(worlds, plans, seeds):
    batch = fly_tours(worlds, plans, [np.random.default_rng(s) for s in seeds])
    for i, (w, p, s) in enumerate(zip(worlds, plans, seeds, strict=True)):
        ref = fly_scalar(w, p, np.random.default_rng(s))
        out = batch.lane(i)
        assert out.steps == ref.steps, f"lane {i}"
        assert out.reached_end == ref.reached_end and out.failsafe == ref.failsafe
        assert out.aborted == ref.aborted
        np.testing.assert_allclose(out.length_m, ref.length_m, rtol=1e-12)
        np.testing.assert_allclose(out.energy_j, ref.energy_j, rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(out.delivered_bits, ref.delivered_bits, rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(out.eligibility, ref.eligibility, rtol=1e-9, atol=1e-9)
    return batch


@pytest.mark.parametrize("kind", ["reference", "half", "learning", "learning-lo"])
def test_single_node_matches_oracle(kind: str) -> None:
    rng = np.random.default_rng(2024)
    worlds = [single_node(rng) for _ in range(24)]
    # Waypoints off the node by N(0, 1), as a learner flies them.
    plans = [
        plan(w, kind, waypoints_m=np.array([w.nodes[0].position_m]) + rng.normal(size=(1, 2)))
        for w in worlds
    ]
    _compare(worlds, plans, range(100, 124))


@pytest.mark.parametrize("kind", ["learning", "learning-lo"])
def test_truncated_eligibility_matches_oracle(kind: str) -> None:
    # The exact truncated-normal score (RadioSpec.truncated_eligibility), lanes mixed with eq. 14
    # as printed: the option must stay in its lane and change only the eligibility.
    rng = np.random.default_rng(2025)
    worlds = [
        dataclasses.replace(w, radio=RadioSpec(truncated_eligibility=bool(i % 2 == 0)))
        for i, w in enumerate(single_node(rng) for _ in range(12))
    ]
    plans = [
        plan(w, kind, waypoints_m=np.array([w.nodes[0].position_m]) + rng.normal(size=(1, 2)))
        for w in worlds
    ]
    batch = _compare(worlds, plans, range(300, 312))
    printed = fly_tours(
        [dataclasses.replace(w, radio=RadioSpec(truncated_eligibility=False)) for w in worlds],
        plans,
        [np.random.default_rng(s) for s in range(300, 312)],
    )
    np.testing.assert_array_equal(batch.energy_j, printed.energy_j)
    np.testing.assert_array_equal(batch.eligibility[1::2], printed.eligibility[1::2])
    moved = np.abs(batch.eligibility[0::2] - printed.eligibility[0::2]).max(axis=(1, 2))
    assert np.all(moved > 1e-3)


@pytest.mark.parametrize("kind", ["learning", "learning-lo"])
def test_sigmoid_noise_matches_oracle(kind: str) -> None:
    # RadioSpec.sigmoid_noise (std σ·g), lanes mixed with eq. 13 as printed and with both
    # eligibility forms: the option stays in its lane; the oracle chains its own scores.
    rng = np.random.default_rng(2026)
    worlds = [
        dataclasses.replace(
            w,
            radio=RadioSpec(sigmoid_noise=i % 2 == 0, truncated_eligibility=i % 4 < 2),
        )
        for i, w in enumerate(single_node(rng) for _ in range(12))
    ]
    plans = [
        plan(w, kind, waypoints_m=np.array([w.nodes[0].position_m]) + rng.normal(size=(1, 2)))
        for w in worlds
    ]
    batch = _compare(worlds, plans, range(400, 412))
    odd_rngs = [np.random.default_rng(s) for s in range(401, 412, 2)]
    alone = fly_tours(worlds[1::2], plans[1::2], odd_rngs)
    np.testing.assert_array_equal(batch.energy_j[1::2], alone.energy_j)
    np.testing.assert_array_equal(batch.eligibility[1::2], alone.eligibility)
    unscaled = fly_tours(
        [dataclasses.replace(w, radio=dataclasses.replace(w.radio, sigmoid_noise=False))
         for w in worlds[0::2]],
        plans[0::2],
        [np.random.default_rng(s) for s in range(400, 412, 2)],
    )  # fmt: skip
    assert np.all(np.abs(batch.energy_j[0::2] - unscaled.energy_j).max(axis=1) > 1e-3)


@pytest.mark.parametrize("kind", ["reference", "half", "learning"])
def test_five_node_matches_oracle(kind: str) -> None:
    rng = np.random.default_rng(77)
    worlds = [five_node(rng) for _ in range(6)]
    plans = [plan(w, kind) for w in worlds]
    _compare(worlds, plans, range(6))


def test_failsafe_and_hardmax_match_oracle() -> None:
    rng = np.random.default_rng(5)
    worlds = [single_node(rng, req_bits=60.0) for _ in range(12)]
    plans = [
        plan(
            w, "learning-lo", d_max_m=[70.0, 90.0, 200.0][i % 3], d_hardmax_m=[110.0, np.inf][i % 2]
        )
        for i, w in enumerate(worlds)
    ]
    batch = _compare(worlds, plans, range(12))
    # The mix must exercise every branch: failsafe on and off, aborted and completed tours.
    assert 0 < batch.failsafe.sum() < 12 and 0 < batch.aborted.sum() < 12


def test_mixed_worlds_in_one_batch_match_oracle() -> None:
    # Lanes differ in ε, interference duty, noise sources (0-2, zero-padded in the batch), loiter
    # direction, speed and turn rate: every per-lane constant must stay in its lane.
    worlds = mixed_worlds(np.random.default_rng(31))
    # Node counts differ between the kinds, so fly the two kinds as two mixed batches.
    for parity in (0, 1):
        ws = worlds[parity::2]
        ps = [plan(w, ["reference", "learning", "half"][k % 3]) for k, w in enumerate(ws)]
        _compare(ws, ps, range(len(ws)))
