"""Random paper problems and plans for the core tests (docs/MODEL.md "Problems")."""

from __future__ import annotations

import dataclasses

import numpy as np

from sitl_sim.core import (
    AircraftSpec,
    NodeTruth,
    NoiseSource,
    RadioSpec,
    ServiceMode,
    TourPlan,
    World,
)


def unit_vector(rng: np.random.Generator) -> tuple[float, float, float]:
    v = rng.normal(size=3)
    return tuple(float(c) for c in v / np.linalg.norm(v))  # type: ignore[return-value]


def single_node(
    rng: np.random.Generator, *, req_bits: float = 20.0, path_loss_exp: float = 2.5
) -> World:
    """a = (−20, 0), c = (20, 0), node uniform in [−5, 5]², random dipole."""
    pos = rng.uniform(-5.0, 5.0, 2)
    node = NodeTruth(
        id="n1",
        position_m=(float(pos[0]), float(pos[1])),
        dipole=unit_vector(rng),
        req_bits=req_bits,
    )
    return World(radio=RadioSpec(path_loss_exp=path_loss_exp), nodes=(node,))


def five_node(rng: np.random.Generator) -> World:
    """Field [0, 40]², 5 nodes, req uniform integers in [10, 30], a = (0, 0), c = (40, 40)."""
    nodes = tuple(
        NodeTruth(
            id=f"n{j + 1}",
            position_m=tuple(float(c) for c in rng.uniform(0, 40, 2)),
            dipole=unit_vector(rng),
            req_bits=float(rng.integers(10, 31)),
        )
        for j in range(5)
    )
    return World(nodes=nodes, start_m=(0.0, 0.0), end_m=(40.0, 40.0))


def mixed_worlds(rng: np.random.Generator, n: int = 12) -> list[World]:
    """Worlds whose every per-lane constant differs: single-node (even i) and five-node (odd i),
    ε, interference duty, 0-2 noise sources, both eligibility forms, both noise forms, loiter
    direction, speed and turn rate. Fly each parity as its own batch (node counts differ)."""
    worlds = []
    for i in range(n):
        base = five_node(rng) if i % 2 else single_node(rng)
        sources = tuple(
            NoiseSource(
                position_m=(
                    float(rng.uniform(-10, 40)),
                    float(rng.uniform(-10, 40)),
                    float(rng.uniform(0, 5)),
                ),
                power_w=float(rng.uniform(1, 20)),
            )
            for _ in range(i % 3)
        )
        worlds.append(
            dataclasses.replace(
                base,
                noise_sources=sources,
                radio=RadioSpec(
                    path_loss_exp=float(rng.choice([2.0, 2.5, 3.0])),
                    interference_duty=float(rng.choice([0.5, 1.0])),
                    truncated_eligibility=bool(i % 3 == 1),
                    sigmoid_noise=bool(i % 5 in (1, 2)),
                ),
                aircraft=AircraftSpec(
                    loiter_clockwise=bool(i % 4 < 2),
                    speed_mps=float(rng.choice([1.0, 1.2])),
                    max_turn_rate_dps=float(rng.choice([20.0, 25.0])),
                ),
            )
        )
    return worlds


def plan(
    world: World,
    kind: str,
    *,
    waypoints_m: np.ndarray | None = None,
    d_max_m: float = np.inf,
    d_hardmax_m: float = np.inf,
) -> TourPlan:
    """``kind``: reference | half | learning (P_target 1, R_T −10 dB, σ 0.2) | learning-lo."""
    n = len(world.nodes)
    wp = np.array([nd.position_m for nd in world.nodes]) if waypoints_m is None else waypoints_m
    p, rt, sigma = {
        "reference": (1.0, -np.inf, 0.0),
        "half": (0.5, -np.inf, 0.0),
        "learning": (1.0, -10.0, 0.2),
        "learning-lo": (0.4, 5.0, 0.2),
    }[kind]
    return TourPlan(
        waypoints_m=wp,
        served_node=np.arange(n),
        mode=ServiceMode.REFERENCE if kind == "reference" else ServiceMode.LEARNING,
        p_target_frac=np.full(n, p),
        rt_db=np.full(n, rt),
        sigma_frac=np.full(n, sigma),
        phi_per_db=np.ones(n),
        d_max_m=d_max_m,
        d_hardmax_m=d_hardmax_m,
    )
