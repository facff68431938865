"""Problem presets: the statistics docs/MODEL.md "Problems" promises, over many seeded draws."""

from __future__ import annotations

import numpy as np
import pytest

from sitl_sim.core.problems import generate_problem, random_unit_vectors


def test_single_node_preset() -> None:
    rng = np.random.default_rng(11)
    problems = [generate_problem("single-node", rng=rng) for _ in range(2000)]
    pos = np.array([p.world.nodes[0].position_m for p in problems])
    assert np.all(np.abs(pos) <= 5.0)
    # Uniform on [-5, 5]: mean 0, std 10/sqrt(12) = 2.887; 2000 draws -> se(mean) = 0.065.
    np.testing.assert_allclose(pos.mean(axis=0), 0.0, atol=0.3)
    np.testing.assert_allclose(pos.std(axis=0), 10 / np.sqrt(12), rtol=0.05)
    for p in problems[:50]:
        assert p.world.start_m == (-20.0, 0.0) and p.world.end_m == (20.0, 0.0)
        assert p.req_bits == (20.0,) == (p.world.nodes[0].req_bits,)
        assert p.assumed_positions_m == (p.world.nodes[0].position_m,)
        assert p.order == "given"


def test_five_node_preset() -> None:
    rng = np.random.default_rng(12)
    problems = [generate_problem("five-node", rng=rng) for _ in range(600)]
    true_m = np.array([[n.position_m for n in p.world.nodes] for p in problems])
    assumed_m = np.array([p.assumed_positions_m for p in problems])
    req = np.array([p.req_bits for p in problems])
    assert true_m.shape == (600, 5, 2)
    assert np.all((true_m >= 0.0) & (true_m <= 40.0))
    assert np.all(req == np.round(req)) and req.min() == 10 and req.max() == 30
    assert set(np.unique(req)) == set(range(10, 31))  # every integer of [10, 30] occurs
    err = (assumed_m - true_m).reshape(-1)
    # 6000 N(0, 3^2) draws: se(std) ~ 3 / sqrt(2 * 6000) = 0.027.
    assert err.std() == pytest.approx(3.0, rel=0.03)
    assert abs(err.mean()) < 0.1
    for p in problems[:20]:
        assert p.world.start_m == (0.0, 0.0) and p.world.end_m == (40.0, 40.0)
        assert p.order == "nearest"
        assert [n.id for n in p.world.nodes] == ["n1", "n2", "n3", "n4", "n5"]


def test_dipoles_are_unit_and_isotropic() -> None:
    v = random_unit_vectors(20000, rng=np.random.default_rng(13))
    np.testing.assert_allclose(np.linalg.norm(v, axis=1), 1.0, rtol=1e-12)
    # Uniform on the sphere: each component is uniform on [-1, 1] (Archimedes), mean 0, var 1/3.
    np.testing.assert_allclose(v.mean(axis=0), 0.0, atol=0.02)
    np.testing.assert_allclose((v**2).mean(axis=0), 1 / 3, atol=0.01)
    world = generate_problem("five-node", rng=np.random.default_rng(5)).world
    for node in world.nodes:
        assert np.linalg.norm(node.dipole) == pytest.approx(1.0, rel=1e-12)


def test_same_seed_same_problem_and_unknown_preset() -> None:
    a = generate_problem("five-node", rng=np.random.default_rng(4))
    b = generate_problem("five-node", rng=np.random.default_rng(4))
    c = generate_problem("five-node", rng=np.random.default_rng(5))
    assert a == b and a != c
    with pytest.raises(ValueError, match="unknown preset 'ten-node'"):
        generate_problem("ten-node", rng=np.random.default_rng(0))
