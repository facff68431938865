"""Tour-level properties of fly_tours and the step API it is built from."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from core_problems import five_node, plan, single_node

from sitl_sim.core import (
    Pose,
    fly_tours,
    start_field,
    start_tours,
    step_field,
    step_tours,
)

FIELDS = (
    "length_m",
    "duration_s",
    "steps",
    "energy_j",
    "delivered_bits",
    "eligibility",
    "failsafe",
    "aborted",
    "reached_end",
)


def _problems(kind: str, n: int, seed: int):
    rng = np.random.default_rng(seed)
    make = five_node if kind.startswith("five") else single_node
    worlds = [make(rng) for _ in range(n)]
    mode = kind.split("-", 1)[1]
    # A soft range keeps low-SNR learning tours short (failsafe) and exercises it on the way.
    d_max_m = 250.0 if kind.startswith("five") else 70.0
    return worlds, [plan(w, mode, d_max_m=d_max_m) for w in worlds]


@pytest.mark.parametrize("kind", ["one-reference", "one-learning", "five-half", "five-learning"])
def test_every_finished_tour_delivers_req_to_every_node(kind: str) -> None:
    worlds, plans = _problems(kind, 16, 3)
    batch = fly_tours(worlds, plans, [np.random.default_rng(i) for i in range(16)])
    req = np.array([[nd.req_bits for nd in w.nodes] for w in worlds])
    assert batch.reached_end.all() and not batch.aborted.any()
    assert np.all(batch.delivered_bits >= req)
    assert np.all(batch.energy_j > 0.0)
    np.testing.assert_array_equal(batch.duration_s, batch.steps * 0.25)
    np.testing.assert_allclose(batch.length_m, batch.steps * 0.25, rtol=1e-12)


def test_energy_is_the_sum_of_power_times_dt() -> None:
    # From the log: E_j = Σ_k P_k·Δt over the steps serving j, except that the completing step
    # is charged only (bits still needed)/(bits it could carry) of Δt. Bits per step are
    # recomputed from the logged power and probe SNR: β·log2(1 + (P/P_max)·SNR)·Δt.
    worlds, plans = _problems("five-learning", 3, 8)
    batch = fly_tours(worlds, plans, [np.random.default_rng(i) for i in range(3)], record=True)
    for i, w in enumerate(worlds):
        tr = batch.trajectories[i]
        assert len(tr.time_s) == batch.steps[i] and tr.time_s[-1] == batch.duration_s[i]
        for j, nd in enumerate(w.nodes):
            k = np.flatnonzero(tr.served_node == j)
            snr = 10.0 ** (tr.probe_snr_db[k, j] / 10.0)
            bits = np.log2(1.0 + tr.power_w[k] / 150.0 * snr) * 0.25
            need_last = nd.req_bits - bits[:-1].sum()
            energy = np.sum(tr.power_w[k[:-1]]) * 0.25 + tr.power_w[k[-1]] * 0.25 * (
                need_last / bits[-1]
            )
            assert 0.0 < need_last <= bits[-1] * (1 + 1e-9)
            assert batch.energy_j[i, j] == pytest.approx(energy, rel=1e-9)


def test_same_seed_same_outcome() -> None:
    worlds, plans = _problems("five-learning", 4, 1)
    a = fly_tours(worlds, plans, [np.random.default_rng(9 + i) for i in range(4)])
    b = fly_tours(worlds, plans, [np.random.default_rng(9 + i) for i in range(4)])
    c = fly_tours(worlds, plans, [np.random.default_rng(99 + i) for i in range(4)])
    for name in FIELDS:
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    assert not np.array_equal(a.energy_j, c.energy_j)  # the draws matter


@pytest.mark.parametrize("kind", ["one-reference", "one-learning", "five-learning"])
def test_batch_of_n_equals_n_single_lanes_exactly(kind: str) -> None:
    # Lanes of different lengths: compaction drops finished rows mid-flight.
    n = 16 if kind.startswith("one") else 4
    worlds, plans = _problems(kind, n, 21)
    batch = fly_tours(worlds, plans, [np.random.default_rng(1000 + i) for i in range(n)])
    assert len(set(batch.steps.tolist())) > 3
    for i in range(n):
        one = fly_tours([worlds[i]], [plans[i]], [np.random.default_rng(1000 + i)])
        for name in FIELDS:
            np.testing.assert_array_equal(getattr(one, name)[0], getattr(batch, name)[i])


def test_step_api_and_external_field_reproduce_fly_tours(monkeypatch: pytest.MonkeyPatch) -> None:
    # fly_tours' numpy path is built from the step API: exact equality (the compiled kernel
    # agrees to ~1 ulp; test_core_compiled.py holds it to that).
    worlds, plans = _problems("five-learning", 2, 4)
    batch = fly_tours(worlds, plans, [np.random.default_rng(i) for i in range(2)], jit=False)
    for i in range(2):
        tour_rngs = [np.random.default_rng(i)]
        state = start_tours([worlds[i]], [plans[i]], tour_rngs)
        # The SITL's external-autopilot mode: its own field fed with the pose, assigned node
        # and on-circle flag from the (here simulated) autopilot, drawing from its own generator.
        field_rngs = [np.random.default_rng(i)]
        fs = start_field(state.lanes.field, rngs=field_rngs)
        while not state.done[0]:
            state = step_tours(state, rngs=tour_rngs)
            pose = Pose(
                x_m=state.position_m[:, 0],
                y_m=state.position_m[:, 1],
                z_m=state.lanes.altitude_m,
                heading_rad=state.heading_rad,
                roll_rad=state.roll_rad,
            )
            fs = step_field(
                fs,
                pose,
                rngs=field_rngs,
                assigned_node=state.field_assigned_node,
                on_circle=state.field_on_circle,
                flown_m=state.flown_m,
            )
            np.testing.assert_array_equal(fs.energy_j, state.field.energy_j)
        assert state.steps[0] == batch.steps[i]
        np.testing.assert_array_equal(state.field.energy_j[0], batch.energy_j[i])
        np.testing.assert_array_equal(fs.remaining_bits, state.field.remaining_bits)


def _generators(obj: object) -> list[str]:
    """Names of the fields (recursively) of a frozen state that hold a Generator."""
    found = []
    for f in dataclasses.fields(obj):
        v = getattr(obj, f.name)
        if dataclasses.is_dataclass(v):
            found += [f"{f.name}.{n}" for n in _generators(v)]
        elif isinstance(v, np.random.Generator) or (
            isinstance(v, tuple) and any(isinstance(x, np.random.Generator) for x in v)
        ):
            found.append(f.name)
    return found


def test_generators_are_arguments_not_state() -> None:
    # Frozen states hold no generator: every step takes the lanes' generators, and a step
    # that must draw a new uniform block draws it from those it is given.
    worlds, plans = _problems("single-learning", 1, 9)
    rng = np.random.default_rng(3)
    state = start_tours(worlds, plans, [rng])
    assert _generators(state) == []
    for _ in range(128):
        state = step_tours(state, rngs=[rng])
    before = rng.bit_generator.state
    state = step_tours(state, rngs=[rng])  # step k = 128 starts a new block
    assert rng.bit_generator.state != before and _generators(state) == []
    with pytest.raises(ValueError, match="need one rng per lane: 2 rngs for 1 lanes"):
        step_tours(state, rngs=[rng, rng])


def test_failsafe_transmits_at_p_max_without_eligibility() -> None:
    # d_max = 0: failsafe from the first step. P_target 0.4 and R_T 5 dB would otherwise draw
    # low powers; now every served step transmits 150 W and adds no eligibility.
    rng = np.random.default_rng(6)
    worlds = [single_node(rng) for _ in range(4)]
    plans = [plan(w, "learning-lo", d_max_m=0.0) for w in worlds]
    batch = fly_tours(worlds, plans, [np.random.default_rng(i) for i in range(4)], record=True)
    assert batch.failsafe.all() and np.all(batch.eligibility == 0.0)
    for tr in batch.trajectories:
        served = tr.served_node >= 0
        assert served.any() and np.all(tr.power_w[served] == 150.0)
    free = fly_tours(
        worlds,
        [plan(w, "learning-lo") for w in worlds],
        [np.random.default_rng(i) for i in range(4)],
    )
    assert not free.failsafe.any() and np.all(free.eligibility != 0.0)


def test_hardmax_aborts_to_c() -> None:
    # req = 400 bit takes the Reference loiter far beyond 60 m; the hard limit sends it to c.
    rng = np.random.default_rng(2)
    worlds = [single_node(rng, req_bits=400.0) for _ in range(3)]
    plans = [plan(w, "reference", d_hardmax_m=60.0) for w in worlds]
    batch = fly_tours(worlds, plans, [np.random.default_rng(i) for i in range(3)])
    assert batch.aborted.all() and batch.reached_end.all()
    assert np.all(batch.delivered_bits < 400.0)
    # From inside [−5, 5]² to c = (20, 0) is at most ~26 m plus a turn.
    assert np.all((batch.length_m > 60.0) & (batch.length_m < 60.0 + 26.0 + 2 * math.pi * 2.87))


def test_max_steps_marks_unfinished_tours_aborted() -> None:
    worlds, plans = _problems("one-reference", 2, 0)
    batch = fly_tours(
        worlds, plans, [np.random.default_rng(0), np.random.default_rng(1)], max_steps=50
    )
    assert np.all(batch.steps == 50) and batch.aborted.all() and not batch.reached_end.any()


def test_batches_need_equal_node_counts() -> None:
    rng = np.random.default_rng(0)
    w1, w5 = single_node(rng), five_node(rng)
    with pytest.raises(ValueError, match="same, non-zero number of nodes"):
        fly_tours(
            [w1, w5],
            [plan(w1, "reference"), plan(w5, "reference")],
            [np.random.default_rng(0), np.random.default_rng(1)],
        )


def test_bad_power_policies_are_refused() -> None:
    rng = np.random.default_rng(0)
    w = single_node(rng)
    good = plan(w, "learning")
    for field_name, value, match in [
        ("sigma_frac", -0.1, "sigma_frac"),
        ("p_target_frac", 1.5, "p_target_frac"),
        ("rt_db", np.nan, "rt_db"),
    ]:
        bad = dataclasses.replace(good, **{field_name: np.array([value])})
        with pytest.raises(ValueError, match=match):
            fly_tours([w], [bad], [np.random.default_rng(0)])
