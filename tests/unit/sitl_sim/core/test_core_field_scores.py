"""The field's eligibility under RadioSpec.sigmoid_noise is the score of the node's draw.

u ~ N(P_target·g, σ·g) on [0, 1], g = 1/(1 + e^{φ(R_T − s)}): the reported (∂/∂P_target,
∂/∂R_T) of log p(u) against central differences of the stdlib log-density, and their Monte-Carlo
means against 0 (also at P_target = 0, where eq. 13 as printed gives R_T no score at all).
"""

from __future__ import annotations

import dataclasses
import math
import statistics

import numpy as np
import pytest

from sitl_sim.core import NodeTruth, RadioSpec, ServiceMode, TourPlan, World
from sitl_sim.core import field as field_module


def _lanes(n: int, *, p_t: float, rt: float, sigma: float, phi: float, truncated: bool,
           sigmoid_noise: bool = True) -> field_module.FieldLanes:  # fmt: skip
    node = NodeTruth(id="n1", position_m=(0.0, 0.0), dipole=(0.0, 0.0, 1.0), req_bits=20.0)
    world = World(
        radio=RadioSpec(truncated_eligibility=truncated, sigmoid_noise=sigmoid_noise),
        nodes=(node,),
    )
    plan = TourPlan(
        waypoints_m=np.zeros((1, 2)), served_node=np.zeros(1, dtype=np.intp),
        mode=ServiceMode.LEARNING, p_target_frac=np.array([p_t]), rt_db=np.array([rt]),
        sigma_frac=np.array([sigma]), phi_per_db=np.array([phi]),
    )  # fmt: skip
    one = field_module.field_lanes([world], [plan], learning=[True], d_max_m=[np.inf])
    col, row = (lambda v: np.repeat(v, n, axis=0)), (lambda v: np.repeat(v, n))
    return dataclasses.replace(
        one,
        p_target_frac=col(one.p_target_frac), rt_db=col(one.rt_db),
        sigma_frac=col(one.sigma_frac), phi_per_db=col(one.phi_per_db),
        truncated_score=row(one.truncated_score), sigmoid_noise=row(one.sigmoid_noise),
    )  # fmt: skip


def _log_p(u: float, p_t: float, rt: float, sigma: float, phi: float, s_db: float,
           truncated: bool) -> float:  # fmt: skip
    g = 1.0 / (1.0 + math.exp(phi * (rt - s_db)))
    nd = statistics.NormalDist(p_t * g, sigma * g)
    mass = nd.cdf(1.0) - nd.cdf(0.0) if truncated else 1.0
    return math.log(nd.pdf(u) / mass)


CASES = [
    # P_target, R_T [dB], σ, φ [1/dB], probe SNR [dB]
    (0.6, -5.0, 0.2, 1.0, -3.0),
    (0.0, -5.0, 0.2, 1.0, -2.0),  # P_target at its floor: R_T still scored
    (1.0, 0.0, 0.2, 0.5, 4.0),
    (0.05, 2.0, 0.5, 1.0, -6.0),  # well below the threshold (g = 3e-4)
    (0.9, -20.0, 0.1, 0.3, -12.0),
]


@pytest.mark.parametrize("truncated", [True, False])
@pytest.mark.parametrize("case", CASES)
def test_eligibility_is_the_derivative_of_log_p(case: tuple[float, ...], truncated: bool) -> None:
    p_t, rt, sigma, phi, s_db = case
    uniforms = np.array([0.03, 0.31, 0.5, 0.77, 0.995])
    lanes = _lanes(len(uniforms), p_t=p_t, rt=rt, sigma=sigma, phi=phi, truncated=truncated)
    n = len(uniforms)
    u, e_p, e_rt = field_module._power_and_eligibility(
        lanes, np.zeros(n, dtype=np.intp), np.full(n, s_db), uniforms, np.zeros(n, dtype=bool)
    )
    h_p, h_r = 1e-6, 1e-5
    for uk, ep, ert in zip(u, e_p, e_rt, strict=True):
        lp = [
            _log_p(float(uk), p, r, sigma, phi, s_db, truncated)
            for p, r in ((p_t + h_p, rt), (p_t - h_p, rt), (p_t, rt + h_r), (p_t, rt - h_r))
        ]
        fd_p = (lp[0] - lp[1]) / (2 * h_p)
        fd_r = (lp[2] - lp[3]) / (2 * h_r)
        np.testing.assert_allclose([ep, ert], [fd_p, fd_r], rtol=1e-5, atol=1e-5)


@pytest.mark.parametrize("case", CASES)
def test_eligibility_has_zero_mean(case: tuple[float, ...]) -> None:
    p_t, rt, sigma, phi, s_db = case
    n = 200_000
    lanes = _lanes(n, p_t=p_t, rt=rt, sigma=sigma, phi=phi, truncated=True)
    rng = np.random.default_rng(31)
    u, e_p, e_rt = field_module._power_and_eligibility(
        lanes, np.zeros(n, dtype=np.intp), np.full(n, s_db), rng.random(n), np.zeros(n, dtype=bool)
    )
    g = 1.0 / (1.0 + math.exp(phi * (rt - s_db)))
    assert u.max() <= 1.0 and u.min() >= 0.0
    assert abs(u.mean() - g * p_t) < 3.0 * g * sigma  # silent below the threshold
    for e in (e_p, e_rt):
        assert e.std() > 0.0
        assert abs(e.mean()) < 5.0 * e.std() / math.sqrt(n), case


def test_eq13_as_printed_gives_r_t_no_score_at_p_target_zero() -> None:
    # The contrast: the paper's std σ (sigmoid_noise false) has ∂log p/∂R_T ∝ P_target = 0.
    n = 8
    for noise, expect_zero in ((False, True), (True, False)):
        lanes = _lanes(n, p_t=0.0, rt=-5.0, sigma=0.2, phi=1.0, truncated=True, sigmoid_noise=noise)
        u, _, e_rt = field_module._power_and_eligibility(
            lanes, np.zeros(n, dtype=np.intp), np.full(n, -7.0), np.linspace(0.05, 0.95, n),
            np.zeros(n, dtype=bool),
        )  # fmt: skip
        assert np.all(e_rt == 0.0) == expect_zero
        # And the power: a σ·√(2/π)-mean floor whatever R_T, or that floor times g = 0.12.
        assert (u.mean() > 0.1) == expect_zero
