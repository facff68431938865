"""Eq. (5)-(6): hand-computed terms for four trials, and a climb on a quadratic toy reward."""

from __future__ import annotations

import numpy as np

from ferry_gcs.learning.learners.reinforce import ascend, project, reinforce_gradient
from ferry_gcs.learning.policies.waypoint import sample_waypoints


def test_terms_for_four_hand_picked_trials() -> None:
    # Column 0: e = [1, −1, 2, 0], r = [−10, −20, −30, −60].
    #   μ = 2/4 = 0.5;  Σe² = 6, Σe²r = −10 − 20 − 120 + 0 = −150, b = −25;
    #   g = ¼[(0.5)(15) + (−1.5)(5) + (1.5)(−5) + (−0.5)(−35)] = ¼[7.5 − 7.5 − 7.5 + 17.5] = 2.5.
    # Column 1: e = 0.5 in every trial: μ = 0.5, b = mean r = −30, e − μ = 0 so g = 0.
    # Column 2: e = 0 everywhere: no information, b := 0, g = 0 (and no division by zero).
    e = np.array([[1.0, 0.5, 0.0], [-1.0, 0.5, 0.0], [2.0, 0.5, 0.0], [0.0, 0.5, 0.0]])
    r = np.array([-10.0, -20.0, -30.0, -60.0])
    terms = reinforce_gradient(e, r)
    np.testing.assert_allclose(terms.mu, [0.5, 0.5, 0.0], rtol=1e-12)
    np.testing.assert_allclose(terms.baseline, [-25.0, -30.0, 0.0], rtol=1e-12)
    np.testing.assert_allclose(terms.gradient, [2.5, 0.0, 0.0], rtol=1e-12, atol=1e-12)


def test_centring_changes_the_estimate() -> None:
    # Without μ (as in [26]) column 0 would be ¼[1·15 + (−1)·5 + 2·(−5) + 0] = 0, not 2.5:
    # the test above therefore pins the centring term, not only the baseline.
    e = np.array([[1.0], [-1.0], [2.0], [0.0]])
    r = np.array([-10.0, -20.0, -30.0, -60.0])
    b = -25.0
    assert np.mean(e[:, 0] * (r - b)) == 0.0
    assert reinforce_gradient(e, r).gradient[0] == 2.5


def test_ascend_is_a_fixed_length_step() -> None:
    # g = (3, 4), |g| = 5, α = 0.5: θ + 0.5·(0.6, 0.8) = (0.3, 0.4).
    np.testing.assert_allclose(ascend(np.zeros(2), np.array([3.0, 4.0]), step_size=0.5), [0.3, 0.4])
    np.testing.assert_array_equal(ascend(np.ones(2), np.zeros(2), step_size=0.5), np.ones(2))


def test_project_clips_to_the_box() -> None:
    out = project(
        np.array([[1.2, -45.0], [0.5, 41.0]]), np.array([0.0, -40.0]), np.array([1.0, 40.0])
    )
    np.testing.assert_array_equal(out, [[1.0, -40.0], [0.5, 40.0]])


def test_reinforce_climbs_a_quadratic_reward() -> None:
    # Toy env: r(u) = −|u − θ*|², u ~ N(θ, I). Epochs of 4 trials, α = 0.5, 60 epochs.
    rng = np.random.default_rng(7)
    target = np.array([1.0, 2.0])
    theta = np.array([5.0, -3.0])  # |θ − θ*| = √(16 + 25) ≈ 6.4: at least 13 steps away
    dist = []
    for _ in range(60):
        draws = [sample_waypoints(theta, 1.0, rng=rng) for _ in range(4)]
        r = np.array([-np.sum((d.u_m - target) ** 2) for d in draws])
        g = reinforce_gradient(np.array([d.grad_log_prob for d in draws]), r).gradient
        theta = ascend(theta, g, step_size=0.5)
        dist.append(np.linalg.norm(theta - target))
    assert dist[0] > 5.5
    assert np.mean(dist[-10:]) < 1.0  # oscillates within ~one step of the optimum
