"""The paper's problem presets (§VI, docs/MODEL.md "Problems"): random worlds from a seeded ``rng``.

``generate_problem(preset, *, rng)`` returns the truth (a ``World``) together with what the
operator is told about it: assumed node positions, data requirements and the visiting order.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sitl_sim.core.spec import NodeTruth, World

__all__ = ["PRESETS", "Problem", "generate_problem", "random_unit_vectors"]

PRESETS: tuple[str, ...] = ("single-node", "five-node")


@dataclass(frozen=True, slots=True, kw_only=True)
class Problem:
    """One random problem: the truth and the operator's view of it."""

    world: World
    assumed_positions_m: tuple[tuple[float, float], ...]
    """Assumed node positions (x, y) in world node order [m]."""
    req_bits: tuple[float, ...]
    """Data requirement per node in world node order [bit] (equal to the world's)."""
    order: str
    """``given`` or ``nearest``: how the mission orders the tour."""


def random_unit_vectors(n: int, *, rng: np.random.Generator) -> np.ndarray:
    """``n`` directions uniform on the unit sphere, shape (n, 3).

    A 3-D standard normal is isotropic, so its direction is uniform on the sphere. A draw
    shorter than 1e-9 (probability ~1e-27) is redrawn so no axis is ill-defined.
    """
    v = rng.standard_normal((n, 3))
    for _ in range(100):
        short = np.linalg.norm(v, axis=1) < 1e-9
        if not short.any():
            break
        v[short] = rng.standard_normal((int(short.sum()), 3))
    unit: np.ndarray = v / np.linalg.norm(v, axis=1, keepdims=True)
    return unit


def generate_problem(preset: str, *, rng: np.random.Generator) -> Problem:
    """Draw one problem of a preset.

    Parameters
    ----------
    preset : {"single-node", "five-node"}
        ``single-node``: a = (−20, 0), c = (20, 0), one node uniform in [−5, 5]², req = 20 bit,
        assumed position = true position, order given. ``five-node`` (§VI-C): five nodes
        uniform in [0, 40]², req uniform integers in [10, 30] bit, assumed = true + N(0, 3²)
        per axis, a = (0, 0), c = (40, 40), order nearest-neighbour over assumed positions.
    rng : numpy.random.Generator
        Source of every draw (positions, then dipoles, then reqs, then position noise).

    Returns
    -------
    Problem
        Radio and aircraft at the paper-scale defaults of ``RadioSpec``/``AircraftSpec``.
    """
    if preset == "single-node":
        return _single_node(rng)
    if preset == "five-node":
        return _five_node(rng)
    raise ValueError(f"unknown preset {preset!r}; expected one of {', '.join(PRESETS)}")


def _single_node(rng: np.random.Generator) -> Problem:
    position_m = rng.uniform(-5.0, 5.0, size=(1, 2))
    dipoles = random_unit_vectors(1, rng=rng)
    req_bits = np.array([20.0])
    return _problem("single-node", position_m, dipoles, req_bits, position_m,
                    start_m=(-20.0, 0.0), end_m=(20.0, 0.0), order="given")  # fmt: skip


def _five_node(rng: np.random.Generator) -> Problem:
    position_m = rng.uniform(0.0, 40.0, size=(5, 2))
    dipoles = random_unit_vectors(5, rng=rng)
    req_bits = rng.integers(10, 30, size=5, endpoint=True).astype(float)
    assumed_m = position_m + rng.normal(0.0, 3.0, size=(5, 2))
    return _problem("five-node", position_m, dipoles, req_bits, assumed_m,
                    start_m=(0.0, 0.0), end_m=(40.0, 40.0), order="nearest")  # fmt: skip


def _problem(
    name: str,
    position_m: np.ndarray,
    dipoles: np.ndarray,
    req_bits: np.ndarray,
    assumed_m: np.ndarray,
    *,
    start_m: tuple[float, float],
    end_m: tuple[float, float],
    order: str,
) -> Problem:
    nodes = tuple(
        NodeTruth(
            id=f"n{j + 1}",
            position_m=(float(position_m[j, 0]), float(position_m[j, 1])),
            dipole=(float(dipoles[j, 0]), float(dipoles[j, 1]), float(dipoles[j, 2])),
            req_bits=float(req_bits[j]),
        )
        for j in range(len(position_m))
    )
    world = World(name=name, nodes=nodes, start_m=start_m, end_m=end_m)
    assumed = tuple((float(x), float(y)) for x, y in assumed_m)
    return Problem(world=world, assumed_positions_m=assumed,
                   req_bits=tuple(float(r) for r in req_bits), order=order)  # fmt: skip
