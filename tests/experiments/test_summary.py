"""Window arithmetic and the summary numbers on hand-built arrays."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from numpy.testing import assert_allclose

from ferry_gcs.experiments.results import LabResults
from ferry_gcs.experiments.runner import split_experiments
from ferry_gcs.experiments.summary import (
    Window,
    has_metapolicy,
    metapolicy_action,
    run_windows,
    summarise,
    trial_windows,
)


@pytest.mark.parametrize(
    ("n_runs", "early", "late"),
    [
        (100, (0, 20), (80, 100)),  # the paper's runs 1-20 and 81-100
        (10, (0, 2), (8, 10)),
        (7, (0, 1), (6, 7)),  # 7 // 5 = 1
        (4, (0, 1), (3, 4)),  # fewer than 5 runs: still one run each
        (1, (0, 1), (0, 1)),  # one run is both windows
    ],
)
def test_run_windows(n_runs: int, early: tuple[int, int], late: tuple[int, int]) -> None:
    w = run_windows(n_runs)
    assert (w["early"].start, w["early"].stop) == early
    assert (w["late"].start, w["late"].stop) == late


@pytest.mark.parametrize(
    ("n_trials", "first", "last"),
    [
        (200, (0, 20), (179, 200)),  # transfer: trials 1-20 and 180-200
        (100, (0, 20), (79, 100)),  # the paper's 1-20 and the last 21 (80-100)
        (41, (0, 20), (20, 41)),  # the shortest run where 20 + 21 do not overlap
        (40, (0, 8), (32, 40)),  # shorter: fifths
        (20, (0, 4), (16, 20)),
        (3, (0, 1), (2, 3)),  # 3 // 5 = 0 → at least one trial
        (1, (0, 1), (0, 1)),
    ],
)
def test_trial_windows(n_trials: int, first: tuple[int, int], last: tuple[int, int]) -> None:
    w = trial_windows(n_trials)
    assert (w["first20"].start, w["first20"].stop) == first
    assert (w["last21"].start, w["last21"].stop) == last


def test_windows_reject_empty_runs() -> None:
    with pytest.raises(ValueError):
        run_windows(0)
    with pytest.raises(ValueError):
        trial_windows(0)


def test_window_label_is_one_based_inclusive() -> None:
    assert Window(79, 100).label() == [80, 100]


def _lab(
    energy: np.ndarray, length: np.ndarray, ref_e: np.ndarray, ref_l: np.ndarray, d_max: np.ndarray
) -> LabResults:
    n_e, n_a, n_r, n_t = energy.shape
    z = np.zeros((n_e, n_r))
    return LabResults(
        name="toy", algorithms=("reference", "pgrl")[:n_a], seed=0, n_trials=n_t,
        energy_j=energy, length_m=length, reference_energy_j=ref_e, reference_length_m=ref_l,
        d_max_m=d_max, quality=np.zeros((n_e, n_a, n_r)),
        theta_meta=np.zeros((n_e, n_a, n_r, 2, 2)),
        shannon_efficiency=np.full((n_e, n_a, n_r), 0.5), per_bit_bound_j=z + 1.0,
        flight_time_bound_j=z + 2.0, oracle_reference_j=z + 3.0,
        best_policy_j=np.full_like(z, np.nan),
        best_policy_length_m=np.full_like(z, np.nan),
        exploit_energy_j=energy[..., -1], exploit_length_m=length[..., -1], samples=())  # fmt: skip


def test_summary_ratios_by_hand() -> None:
    # 2 experiments × 2 algorithms × 5 runs × 5 trials: windows are run 1 / run 5, trial 1 / 5.
    n_e, n_a, n_r, n_t = 2, 2, 5, 5
    ref_e = np.array([[100.0] * 5, [200.0] * 5])
    ref_l = np.array([[50.0] * 5, [40.0] * 5])
    d_max = 2.0 * ref_l
    energy = np.zeros((n_e, n_a, n_r, n_t))
    length = np.zeros((n_e, n_a, n_r, n_t))
    energy[:, 0] = ref_e[:, :, None]
    length[:, 0] = ref_l[:, :, None]
    # pgrl: experiment 0 at 50 J and 60 m everywhere, experiment 1 at 50 J and 90 m (> d_max=80
    # only in the late run's last trial).
    energy[:, 1] = 50.0
    length[0, 1] = 60.0
    length[1, 1] = 70.0
    length[1, 1, 4, 4] = 90.0
    body = summarise(_lab(energy, length, ref_e, ref_l, d_max))
    assert body["summary"]["reference"]["early"]["first20"] == {
        "energy_ratio": 1.0,
        "length_ratio": 1.0,
        "overrun_fraction": 0.0,
    }
    late_last = body["summary"]["pgrl"]["late"]["last21"]
    # energy: mean(50/100, 50/200) = 0.375; length: mean(60/50, 90/40) = mean(1.2, 2.25) = 1.725;
    # overrun: one of the two (experiment, trial) cells = 0.5.
    assert_allclose(late_last["energy_ratio"], 0.375, rtol=1e-12)
    assert_allclose(late_last["length_ratio"], 1.725, rtol=1e-12)
    assert late_last["overrun_fraction"] == 0.5
    # cost = energy + overrun^3: experiment 1's last trial overruns 90 − 80 = 10 m → 1000;
    # mean((50 + 0)/100, (50 + 1000)/200) = mean(0.5, 5.25) = 2.875.
    assert_allclose(body["cost_ratio"]["pgrl"]["late"]["last21"], 2.875, rtol=1e-12)
    assert_allclose(body["cost_ratio"]["pgrl"]["early"]["first20"], 0.375, rtol=1e-12)
    early_first = body["summary"]["pgrl"]["early"]["first20"]
    assert_allclose(early_first["length_ratio"], (1.2 + 1.75) / 2, rtol=1e-12)
    assert early_first["overrun_fraction"] == 0.0
    # Curves are log2 of the mean ratio per trial: trial 5 of the late run is log2(1.725).
    assert_allclose(body["curves"]["pgrl"]["late"]["length_log2_ratio"][4], np.log2(1.725))
    assert body["windows"] == {
        "runs": {"early": [1, 1], "late": [5, 5]},
        "trials": {"first20": [1, 1], "last21": [5, 5]},
    }
    # Bounds are means of bound/E_ref: per bit = mean(1/100, 1/200) = 0.0075.
    assert_allclose(body["bounds"]["per_bit_ratio"], 0.0075, rtol=1e-12)
    assert body["bounds"]["best_policy_problems"] == 0


def test_transferred_metapolicy_crosses_zero_where_model_md_says() -> None:
    # Eq. 22: ΔP_target = tanh(1.70·s − 1.61) = 0 at s = 1.61/1.70 = 0.947;
    # ΔR_T = tanh(−1.16·s + 1.34) = 0 at s = 1.34/1.16 = 1.155.
    theta = np.array([[1.70, -1.16], [-1.61, 1.34]])
    act = metapolicy_action(theta, np.array([1.61 / 1.70, 1.34 / 1.16, 0.0]))
    assert_allclose(act[0, 0], 0.0, atol=1e-12)
    assert_allclose(act[1, 1], 0.0, atol=1e-12)
    assert_allclose(act[2], np.tanh([-1.61, 1.34]), rtol=1e-12)


def test_every_metapolicy_lane_gets_its_zero_crossings_variants_too() -> None:
    # Lanes: reference, pgrl (no Θ), pgrl-mu, pgrl-mu/paper, autodetect/plain, pgrl/paper.
    lanes = ("reference", "pgrl", "pgrl-mu", "pgrl-mu/paper", "autodetect/plain", "pgrl/paper")
    n_e, n_a, n_r, n_t = 2, len(lanes), 3, 5
    ones = np.ones((n_e, n_r))
    energy = np.full((n_e, n_a, n_r, n_t), 50.0)
    lab = _lab(energy[:, :2], energy[:, :2], 100.0 * ones, 50.0 * ones, 100.0 * ones)
    # Θ after the last run, per experiment: [[w_P, w_R], [b_P, b_R]]; crossing s = −b/w.
    theta = np.zeros((n_e, n_a, n_r, 2, 2))
    theta[:, 2, -1] = [[[1.70, -1.16], [-1.61, 1.34]], [[2.0, 1.0], [-1.0, 0.5]]]
    theta[:, 3, -1] = [[[1.0, 0.0], [-0.8, 0.0]], [[-1.0, 4.0], [-0.9, -2.0]]]
    theta[:, 4, -1] = [[[0.5, 1.0], [-0.5, -3.0]], [[3.0, 2.0], [-2.4, 1.0]]]
    lab = dataclasses.replace(
        lab,
        algorithms=lanes,
        energy_j=energy,
        length_m=energy,
        quality=np.zeros((n_e, n_a, n_r)),
        theta_meta=theta,
        shannon_efficiency=np.full((n_e, n_a, n_r), 0.5),
        exploit_energy_j=energy[..., -1],
        exploit_length_m=energy[..., -1],
    )
    assert [has_metapolicy(lane) for lane in lanes] == [False, False, True, True, True, False]
    meta = summarise(lab)["metapolicy"]
    assert list(meta) == ["pgrl-mu", "pgrl-mu/paper", "autodetect/plain"]
    z = {lane: m["zero_crossings"] for lane, m in meta.items()}
    assert_allclose(z["pgrl-mu"]["p_target_crossing"], [1.61 / 1.70, 0.5], rtol=1e-12)
    assert_allclose(z["pgrl-mu"]["rt_crossing"], [1.34 / 1.16, -0.5], rtol=1e-12)
    assert z["pgrl-mu"]["p_target_shape"] == 0.5  # 0.947 in [0.6, 1.1]; 0.5 is not
    # pgrl-mu/paper: 0.8 with w > 0 counts; −0.9 with w < 0 does not; R_T's w = 0: no crossing.
    assert_allclose(z["pgrl-mu/paper"]["p_target_crossing"], [0.8, -0.9], rtol=1e-12)
    assert np.isnan(z["pgrl-mu/paper"]["rt_crossing"][0])
    assert_allclose(z["pgrl-mu/paper"]["rt_crossing"][1], 0.5, rtol=1e-12)
    assert z["pgrl-mu/paper"]["p_target_shape"] == 0.5
    assert_allclose(z["autodetect/plain"]["p_target_crossing"], [1.0, 0.8], rtol=1e-12)
    assert z["autodetect/plain"]["p_target_shape"] == 1.0
    assert_allclose(z["autodetect/plain"]["p_target_crossing_median"], 0.9, rtol=1e-12)


@pytest.mark.parametrize(
    ("n", "jobs", "groups"),
    [
        (5, 2, [(0, 1, 2), (3, 4)]),
        (2, 4, [(0,), (1,)]),  # never an empty job
        (50, 1, [tuple(range(50))]),
    ],
)
def test_split_experiments(n: int, jobs: int, groups: list[tuple[int, ...]]) -> None:
    assert split_experiments(n, jobs) == groups
