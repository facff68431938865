"""Kinematics and guidance: loiter radius, roll, bank into the turn, the end-point guard."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sitl_sim.core import (
    AircraftSpec,
    advance,
    dorsal_axis,
    goto_turn_rate_rps,
    loiter_approach_turn_rate_rps,
    roll_rad,
)

AC = AircraftSpec()


def test_turn_radius_at_paper_scale() -> None:
    # r = v/ω = 1/(20·π/180) = 2.864789 m.
    assert AC.turn_radius_m == pytest.approx(2.864789, abs=1e-6)


def test_loiter_at_max_rate_flies_a_circle_of_radius_v_over_omega() -> None:
    # 72 steps of ωΔt = 5° close the circle (18 s); the polygon's circumradius is
    # v·Δt/(2 sin(ωΔt/2)) = 0.25/(2·sin 2.5°) = 2.865703 m, within 0.04 % of v/ω.
    x, y, h = np.zeros(1), np.zeros(1), np.zeros(1)
    pts = []
    for _ in range(72):
        x, y, h = advance(x, y, h, np.array([AC.max_turn_rate_rps]), speed_mps=1.0, dt_s=0.25)
        pts.append((x[0], y[0]))
    pts = np.array(pts)
    centre = pts.mean(axis=0)
    radii = np.hypot(*(pts - centre).T)
    np.testing.assert_allclose(radii, 0.25 / (2 * math.sin(math.radians(2.5))), rtol=1e-9)
    assert radii[0] == pytest.approx(AC.turn_radius_m, rel=4e-4)
    assert pts[-1] == pytest.approx((0.0, 0.0), abs=1e-12)  # back at the start


def test_roll_is_54_degrees_at_max_rate_and_0_straight() -> None:
    # ψ = 90°·tanh(2·0.349066 rad/s) = 54.286°.
    assert math.degrees(roll_rad(np.array(AC.max_turn_rate_rps))) == pytest.approx(54.286, abs=1e-3)
    assert roll_rad(np.array(0.0)) == 0.0


@pytest.mark.parametrize("direction", [1.0, -1.0])
def test_dorsal_axis_tilts_toward_the_turn_centre(direction: float) -> None:
    # Heading east (h = π/2); a right turn (+) has its centre to the south, a left turn to the
    # north. The dorsal axis' horizontal part must point at the centre.
    h = np.array(math.pi / 2)
    ex, ey, ez = dorsal_axis(h, roll_rad(np.array(direction * AC.max_turn_rate_rps)))
    centre_dir = np.array([0.0, -direction])
    assert float(ex) == pytest.approx(0.0, abs=1e-15)
    toward_centre = np.dot([float(ex), float(ey)], centre_dir)
    assert toward_centre == pytest.approx(math.sin(math.radians(54.286)), abs=1e-5)
    assert float(ez) == pytest.approx(math.cos(math.radians(54.286)), abs=1e-5)
    # A full loiter keeps the centre on the dorsal side: simulate and compare with the centroid.
    x, y, hh = np.zeros(1), np.zeros(1), h.reshape(1)
    turn = np.array([direction * AC.max_turn_rate_rps])
    for _ in range(17):
        x, y, hh = advance(x, y, hh, turn, speed_mps=1.0, dt_s=0.25)
        ax, ay, _ = dorsal_axis(hh, roll_rad(turn))
        to_centre = np.array([0.0, -direction * 2.8657]) - [x[0], y[0]]
        assert np.dot([ax[0], ay[0]], to_centre) > 0.0


def test_approach_aims_at_the_tangent_point() -> None:
    # From (−10, 0) heading east toward a clockwise circle about the origin: desired course is
    # bearing 90° minus asin(r/10) = 90° − 16.65°, so the aircraft turns left (negative).
    turn = loiter_approach_turn_rate_rps(
        np.array([-10.0]),
        np.zeros(1),
        np.array([math.pi / 2]),
        np.zeros(1),
        np.zeros(1),
        radius_m=AC.turn_radius_m,
        direction=1.0,
        omega_rps=AC.max_turn_rate_rps,
        dt_s=0.25,
    )
    assert turn[0] == -AC.max_turn_rate_rps
    # Aligned exactly with the tangent: no command.
    off = math.asin(AC.turn_radius_m / 10.0)
    turn = loiter_approach_turn_rate_rps(
        np.array([-10.0]),
        np.zeros(1),
        np.array([math.pi / 2 - off]),
        np.zeros(1),
        np.zeros(1),
        radius_m=AC.turn_radius_m,
        direction=1.0,
        omega_rps=AC.max_turn_rate_rps,
        dt_s=0.25,
    )
    assert turn[0] == pytest.approx(0.0, abs=1e-12)


def _fly_to(target, guarded: bool, steps: int = 4000) -> int | None:
    x, y, h = np.zeros(1), np.zeros(1), np.zeros(1)  # heading north
    guard = np.zeros(1, dtype=bool)
    for k in range(steps):
        turn, guard = goto_turn_rate_rps(
            x,
            y,
            h,
            np.array([target[0]]),
            np.array([target[1]]),
            guard,
            radius_m=AC.turn_radius_m,
            omega_rps=AC.max_turn_rate_rps,
            dt_s=0.25,
        )
        if not guarded:
            guard = np.zeros(1, dtype=bool)
        x, y, h = advance(x, y, h, turn, speed_mps=1.0, dt_s=0.25)
        if math.hypot(target[0] - x[0], target[1] - y[0]) <= AC.acceptance_radius_m:
            return k + 1
    return None


def test_end_point_guard_prevents_orbiting_c() -> None:
    # c = (2.5, 0.4) lies inside the right turn circle (centre (r, 0)) of an aircraft at the
    # origin heading north: turning at ω it orbits c at ~0.4 m from the circle forever.
    target = (2.5, 0.4)
    assert _fly_to(target, guarded=False) is None
    steps = _fly_to(target, guarded=True)
    assert steps is not None and steps < 200
    # Straight ahead: the guard never engages and the aircraft flies 10 m in 36 steps (9 m).
    assert _fly_to((0.0, 10.0), guarded=True) == 36
