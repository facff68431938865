"""The lower bounds and the water-filling oracle against hand-derived values."""

from __future__ import annotations

import math

import numpy as np
from numpy.testing import assert_allclose

from ferry_gcs.experiments.bounds import (
    flight_time_bound_j,
    max_channel_gain,
    per_bit_bound_j,
    water_filling_energy_j,
)

P_MAX_W = 150.0


def test_constant_snr_gives_the_closed_form() -> None:
    # Constant s = 10 (10 dB) over K = 40 steps of 0.25 s (T = 10 s), req = 20 bit, β = 1:
    # by symmetry the power is constant, 10·log2(1 + 10·P/150) = 20 → P = 150·(2² − 1)/10 = 45 W,
    # E = 45 W · 10 s = 450 J.
    out = water_filling_energy_j(np.full((1, 40), 10.0), np.array([20.0]),
                                 dt_s=0.25, p_max_w=P_MAX_W, bandwidth_hz=1.0)  # fmt: skip
    assert out.feasible.tolist() == [True]
    assert_allclose(out.energy_j, [450.0], rtol=1e-9)
    # The water level λ = P + P_max/s = 45 + 15 = 60 W.
    assert_allclose(out.lam_w, [60.0], rtol=1e-9)


def test_two_levels_both_active() -> None:
    # Steps of Δt = 1 s with s = 100 and s = 10 (20 dB, 10 dB). With both active,
    # 1 + s·(λ − 150/s)/150 = s·λ/150, so bits = log2(100λ/150) + log2(10λ/150)
    # = log2(λ²·1000/22500).
    # Choose λ = 45: bits = log2(90); powers 45 − 1.5 = 43.5 W and 45 − 15 = 30 W, E = 73.5 J.
    out = water_filling_energy_j(np.array([[20.0, 10.0]]), np.array([math.log2(90.0)]),
                                 dt_s=1.0, p_max_w=P_MAX_W, bandwidth_hz=1.0)  # fmt: skip
    assert_allclose(out.energy_j, [73.5], rtol=1e-9)
    assert_allclose(out.lam_w, [45.0], rtol=1e-9)


def test_two_levels_only_the_good_step_active() -> None:
    # Same steps, req = 3 bit: log2(100λ/150) = 3 → λ = 12 W < 15 W, so the s = 10 step is dry.
    # E = 12 − 1.5 = 10.5 J.
    out = water_filling_energy_j(np.array([[20.0, 10.0]]), np.array([3.0]),
                                 dt_s=1.0, p_max_w=P_MAX_W, bandwidth_hz=1.0)  # fmt: skip
    assert_allclose(out.energy_j, [10.5], rtol=1e-9)


def test_power_ceiling_binds_and_padding_is_ignored() -> None:
    # s = 1 (0 dB) for 2 steps of 1 s plus NaN/-inf padding: full power gives 2·log2(2) = 2 bit.
    # req = 2 needs exactly P_max in both steps: E = 300 J. req = 2.5 is infeasible.
    snr = np.array([[0.0, 0.0, np.nan, -np.inf]] * 2)
    out = water_filling_energy_j(snr, np.array([2.0, 2.5]),
                                 dt_s=1.0, p_max_w=P_MAX_W, bandwidth_hz=1.0)  # fmt: skip
    assert out.feasible.tolist() == [True, False]
    assert_allclose(out.energy_j[0], 300.0, rtol=1e-9)
    assert out.energy_j[1] == np.inf


def test_oracle_never_beats_itself_and_undercuts_any_feasible_schedule() -> None:
    # Any schedule that delivers req over the trace costs at least the oracle's energy.
    rng = np.random.default_rng(3)
    snr_db = rng.uniform(-15.0, 15.0, size=(20, 60))
    dt_s = 0.25
    u = rng.uniform(0.2, 1.0, size=snr_db.shape)
    s = 10.0 ** (snr_db / 10.0)
    bits = (dt_s * np.log2(1.0 + s * u)).sum(axis=1)
    flown_j = (u * P_MAX_W * dt_s).sum(axis=1)
    out = water_filling_energy_j(snr_db, bits, dt_s=dt_s, p_max_w=P_MAX_W, bandwidth_hz=1.0)
    assert out.feasible.all()
    assert (out.energy_j <= flown_j + 1e-9).all()
    # The oracle is strictly better than a random schedule on these traces.
    assert (out.energy_j < 0.99 * flown_j).all()


def test_analytic_bounds_hand_values() -> None:
    # g_max at altitude 3 m with ε = 2.5: 3^−2.5 = 1/15.588457 = 0.0641500.
    g = max_channel_gain(3.0, 2.5)
    assert_allclose(g, 3.0**-2.5, rtol=1e-12)
    # Below d0 the clamp holds the gain at 1.
    assert max_channel_gain(0.5, 2.5) == 1.0
    # Per bit: 20 bit · 2 W · ln2 / (1 Hz · 3^−2.5) = 27.7259 · 15.588457 = 432.199 J.
    assert_allclose(per_bit_bound_j(20.0, noise_w=2.0, bandwidth_hz=1.0, g_max=g),
                    20.0 * 2.0 * math.log(2.0) * 3.0**2.5, rtol=1e-12)  # fmt: skip
    # Flight time T = 10 s, req = 20: (2·10/g)·(2² − 1) = 60·15.588457 = 935.307 J.
    assert_allclose(flight_time_bound_j(20.0, flight_time_s=10.0, noise_w=2.0,
                                        bandwidth_hz=1.0, g_max=g),
                    60.0 * 3.0**2.5, rtol=1e-12)  # fmt: skip


def test_flight_time_bound_tends_to_the_per_bit_bound() -> None:
    # (T·(2^{req/T} − 1)) → req·ln2 as T → ∞, and it is always above it (convexity of 2^x).
    kw = {"noise_w": 2.0, "bandwidth_hz": 1.0, "g_max": 0.064}
    per_bit = per_bit_bound_j(20.0, **kw)
    times_s = [10.0, 100.0, 1e4, 1e7]
    bounds = [flight_time_bound_j(20.0, flight_time_s=t, **kw) for t in times_s]
    assert all(b > per_bit for b in bounds)
    assert bounds == sorted(bounds, reverse=True)
    assert_allclose(bounds[-1], per_bit, rtol=1e-5)


def test_oracle_matches_flight_time_bound_at_constant_best_gain() -> None:
    # A trace held at the best gain for the whole T is exactly the flight-time bound's case:
    # probe SNR at P_max is s = g·P_max/N.
    g, n_w, dt_s, k = 0.064, 2.0, 0.25, 400
    s_db = 10.0 * math.log10(g * P_MAX_W / n_w)
    out = water_filling_energy_j(np.full((1, k), s_db), np.array([20.0]),
                                 dt_s=dt_s, p_max_w=P_MAX_W, bandwidth_hz=1.0)  # fmt: skip
    bound = flight_time_bound_j(20.0, flight_time_s=k * dt_s, noise_w=n_w, bandwidth_hz=1.0,
                                g_max=g)  # fmt: skip
    assert_allclose(out.energy_j[0], bound, rtol=1e-9)


def test_a_row_does_not_depend_on_its_batch() -> None:
    # Padding and companions must not change a row's bits (the lab's --jobs invariance).
    rng = np.random.default_rng(8)
    row = rng.uniform(-20.0, 10.0, size=(1, 37))
    alone = water_filling_energy_j(row, np.array([5.0]), dt_s=0.25, p_max_w=P_MAX_W,
                                   bandwidth_hz=1.0)  # fmt: skip
    padded = np.full((3, 300), np.nan)
    padded[0] = rng.uniform(-20.0, 10.0, size=300)
    padded[1, :37] = row[0]
    padded[2, :10] = 5.0
    batch = water_filling_energy_j(padded, np.array([9.0, 5.0, 1.0]), dt_s=0.25,
                                   p_max_w=P_MAX_W, bandwidth_hz=1.0)  # fmt: skip
    assert batch.energy_j[1] == alone.energy_j[0]
    assert batch.lam_w[1] == alone.lam_w[0]
