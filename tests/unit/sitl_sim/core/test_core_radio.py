"""Eqs. (1)-(4) against hand-derived values (docs/MODEL.md "Radio"; gain constant 1.5 left out)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sitl_sim.core import Pose, field_lanes, radio, start_field, step_field
from sitl_sim.core.kinematics import dorsal_axis, roll_rad
from sitl_sim.core.spec import NodeTruth, NoiseSource, World

LEVEL = (np.zeros((1, 1)), np.zeros((1, 1)), np.ones((1, 1)))


def _gain(aircraft, axis, node, dipole, eps=2.5):
    col = lambda v: tuple(np.full((1, 1), c) for c in v)  # noqa: E731
    return float(
        radio.link_gain(col(aircraft), col(axis), col(node), col(dipole), path_loss_exp=eps)[0, 0]
    )


def test_node_straight_below_level_flight_is_a_null() -> None:
    # Dorsal axis (0, 0, 1) points straight at the node below: ξ_ab = 0, sin² = 0.
    assert _gain((0, 0, 3), (0, 0, 1), (0, 0, 0), (1, 0, 0)) == 0.0
    snr = radio.probe_snr(
        np.zeros((1, 1)), np.ones((1, 1), bool), p_max_w=150, noise_w=2, interference_duty=1.0
    )
    assert radio.snr_db(snr)[0, 0] == -300.0


def test_banked_on_the_loiter_circle_is_near_broadside() -> None:
    # Clockwise loiter at ω = 20°/s about a node at the origin, aircraft at the circle's west
    # point (−r, 0, 3) heading north. ψ = 90°·tanh(2·0.349066) = 90°·0.603181 = 54.2862°; the
    # dorsal axis (sinψ cos0, −sinψ sin0, cosψ) = (0.811943, 0, 0.583736) tilts east, toward
    # the centre. d = (r, 0, −3), r = 2.864789, |d| = 4.148134:
    # cos ξ = (0.811943·2.864789 − 3·0.583736)/4.148134 = 0.138578, sin²ξ = 0.980796 (near
    # broadside). Node dipole (0, 1, 0) ⟂ d: sin² = 1. Path gain |d|^−2.5 = 0.0285344.
    omega = math.radians(20.0)
    r = 1.0 / omega
    psi = float(roll_rad(np.array(omega)))
    assert psi == pytest.approx(math.radians(54.2862), abs=1e-5)
    axis = tuple(float(c) for c in dorsal_axis(np.array(0.0), np.array(psi)))
    assert axis[0] > 0.8 and axis[1] == 0.0
    cos_xi = (axis[0] * r - 3.0 * axis[2]) / math.sqrt(r * r + 9.0)
    assert cos_xi == pytest.approx(0.138578, abs=1e-6)
    expected = (1.0 - cos_xi**2) * (r * r + 9.0) ** -1.25
    assert expected == pytest.approx(0.980796 * 0.0285344, rel=1e-5)
    assert _gain((-r, 0, 3), axis, (0, 0, 0), (0, 1, 0)) == pytest.approx(expected, rel=1e-12)


def _world(nodes, sources=()):
    return World(nodes=tuple(nodes), noise_sources=tuple(sources))


def _snr_at(world, has_data):
    # Aircraft level at (4, 0, 3); every node at the origin: d = (−4, 0, −3), |d| = 5.
    lanes = field_lanes([world], [_Policy(len(world.nodes))], learning=[True], d_max_m=[np.inf])
    pose = Pose(
        x_m=np.array([4.0]),
        y_m=np.zeros(1),
        z_m=np.array([3.0]),
        heading_rad=np.zeros(1),
        roll_rad=np.zeros(1),
    )
    from sitl_sim.core.field import _probe

    return _probe(lanes, pose, np.array([has_data]))[0]


class _Policy:
    def __init__(self, n: int) -> None:
        self.p_target_frac = np.ones(n)
        self.rt_db = np.full(n, -np.inf)
        self.sigma_frac = np.zeros(n)
        self.phi_per_db = np.ones(n)


# Level dorsal axis vs d = (−4, 0, −3)/5: cos ξ = 3/5, sin² = 16/25. Node dipole (0, 1, 0) ⟂ d.
# Path gain 5^−2.5 = 0.0178885; P' = 150·0.64·0.0178885 = 1.717300 W.
S_W = 150.0 * 0.64 * 5.0**-2.5
NODE = NodeTruth(id="n", position_m=(0.0, 0.0), dipole=(0.0, 1.0, 0.0), req_bits=20.0)


def test_snr_and_rate_at_five_metres() -> None:
    assert S_W == pytest.approx(1.717300, abs=1e-6)
    snr = _snr_at(_world([NODE]), [True])
    assert snr[0] == pytest.approx(S_W / 2.0, rel=1e-12)  # N = 2: SNR = 0.858650
    rate = radio.shannon_rate_bps(snr)
    assert rate[0] == pytest.approx(0.894255, abs=1e-6)  # log2(1.858650) bit/s


def test_interference_from_other_nodes_that_still_hold_data() -> None:
    # Two identical nodes: each sees the other at duty·P_max: SNR = S/(N + S) while both talk.
    snr = _snr_at(_world([NODE, NODE]), [True, True])
    np.testing.assert_allclose(snr, S_W / (2.0 + S_W), rtol=1e-12)
    # Once node 2 is done it no longer interferes with node 1 (node 2 still sees node 1).
    snr = _snr_at(_world([NODE, NODE]), [True, False])
    np.testing.assert_allclose(snr, [S_W / 2.0, S_W / (2.0 + S_W)], rtol=1e-12)


def test_point_noise_source_adds_to_the_noise_floor() -> None:
    # Isotropic 10 W source at (4, 2, 3): 2 m from the aircraft, 10·2^−2.5 = 1.767767 W.
    src = NoiseSource(position_m=(4.0, 2.0, 3.0), power_w=10.0)
    snr = _snr_at(_world([NODE], [src]), [True])
    assert snr[0] == pytest.approx(S_W / (2.0 + 1.767767), rel=1e-6)


def test_d0_clamp() -> None:
    # Closer than d0 = 1 m the path gain is 1, not > 1.
    assert radio.path_gain(np.array(0.25), path_loss_exp=2.5) == 1.0
    assert radio.path_gain(np.array(4.0), path_loss_exp=2.0) == pytest.approx(0.25)


def test_field_step_charges_only_the_completing_fraction() -> None:
    # Level flight over the 5 m geometry, half power: rate = log2(1 + 0.5·0.858650) = 0.515334,
    # Δt = 0.25: 0.128834 bit per step. With req = 0.2 bit the second step needs
    # (0.2 − 0.128834)/0.128834 = 0.552391 of Δt: energy = 75·0.25·(1 + 0.552391) = 29.10733 J.
    node = NodeTruth(id="n", position_m=(0.0, 0.0), dipole=(0.0, 1.0, 0.0), req_bits=0.2)
    pol = _Policy(1)
    pol.p_target_frac = np.array([0.5])
    lanes = field_lanes([_world([node])], [pol], learning=[True], d_max_m=[np.inf])
    rngs = [np.random.default_rng(0)]
    state = start_field(lanes, rngs=rngs)
    pose = Pose(
        x_m=np.array([4.0]),
        y_m=np.zeros(1),
        z_m=np.array([3.0]),
        heading_rad=np.zeros(1),
        roll_rad=np.zeros(1),
    )
    kw = dict(assigned_node=np.array([0]), on_circle=np.array([False]), flown_m=np.zeros(1))
    for _ in range(3):
        state = step_field(state, pose, rngs=rngs, **kw)
    bits = 0.25 * math.log2(1.0 + 0.5 * S_W / 2.0)
    assert bits == pytest.approx(0.128834, abs=1e-6)
    assert state.energy_j[0, 0] == pytest.approx(75.0 * 0.25 * (1.0 + (0.2 - bits) / bits))
    assert state.energy_j[0, 0] == pytest.approx(29.10733, abs=1e-4)
    assert state.delivered_bits[0, 0] == 0.2 and state.served_node[0] == -1
