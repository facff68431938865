"""Calibrate the propagation decay ε (docs/MODEL.md "Propagation decay ε"): Half-power vs Reference.

50 random single-node problems (a = (−20, 0), c = (20, 0), node uniform in [−5, 5]², dipole
uniform on the sphere), each flown by Reference (full power, target node only) and Half-power
(waypoint at the true node, 0.5·P_max, LEARNING service), at req = 20 and 120 bit, for
ε ∈ {2, 2.25, 2.5, 2.75, 3}. Ratios are per problem, then averaged (arithmetic mean, and the
geometric mean 2^mean(log2) that the paper's log2 plots imply).

Usage: ``python benchmarks/calibrate_eps.py [--problems 50] [--seed 20240601] [--json PATH]``
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from sitl_sim.core import NodeTruth, RadioSpec, ServiceMode, TourPlan, World, fly_tours

EPSILONS = (2.0, 2.25, 2.5, 2.75, 3.0)
REQS = (20.0, 120.0)


def problems(n: int, seed: int) -> list[tuple[tuple[float, float], tuple[float, float, float]]]:
    """Node positions and unit dipoles, the same for every ε and req."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        pos = rng.uniform(-5.0, 5.0, 2)
        d = rng.normal(size=3)
        d /= np.linalg.norm(d)
        out.append(((float(pos[0]), float(pos[1])), (float(d[0]), float(d[1]), float(d[2]))))
    return out


def _plan(world: World, p_target: float, mode: ServiceMode) -> TourPlan:
    return TourPlan(
        waypoints_m=np.array([world.nodes[0].position_m]),
        served_node=np.array([0]),
        mode=mode,
        p_target_frac=np.array([p_target]),
        rt_db=np.array([-np.inf]),
        sigma_frac=np.zeros(1),
        phi_per_db=np.ones(1),
    )


def row(probs, eps: float, req: float) -> dict[str, float]:
    worlds = [
        World(
            radio=RadioSpec(path_loss_exp=eps),
            nodes=(NodeTruth(id="n1", position_m=p, dipole=d, req_bits=req),),
        )
        for p, d in probs
    ]
    rngs = [np.random.default_rng(0) for _ in worlds]  # deterministic policies: never drawn
    ref = fly_tours(worlds, [_plan(w, 1.0, ServiceMode.REFERENCE) for w in worlds], rngs)
    half = fly_tours(worlds, [_plan(w, 0.5, ServiceMode.LEARNING) for w in worlds], rngs)
    e_ratio = half.energy_j[:, 0] / ref.energy_j[:, 0]
    d_ratio = half.length_m / ref.length_m
    return {
        "eps": eps,
        "req_bits": req,
        "energy_ratio_mean": float(e_ratio.mean()),
        "energy_ratio_geo": float(2.0 ** np.mean(np.log2(e_ratio))),
        "length_ratio_mean": float(d_ratio.mean()),
        "length_ratio_geo": float(2.0 ** np.mean(np.log2(d_ratio))),
        "ref_energy_j": float(ref.energy_j.mean()),
        "ref_length_m": float(ref.length_m.mean()),
        "ref_steps": float(ref.steps.mean()),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--problems", type=int, default=50)
    ap.add_argument("--seed", type=int, default=20240601)
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args()
    probs = problems(args.problems, args.seed)
    rows = [row(probs, eps, req) for req in REQS for eps in EPSILONS]
    print(
        f"{'req':>5} {'eps':>5} {'E_half/E_ref':>13} {'(geo)':>7} {'d_half/d_ref':>13} "
        f"{'(geo)':>7} {'E_ref':>9} {'d_ref':>7} {'steps':>7}"
    )
    for r in rows:
        print(
            f"{r['req_bits']:5.0f} {r['eps']:5.2f} {r['energy_ratio_mean']:13.3f} "
            f"{r['energy_ratio_geo']:7.3f} {r['length_ratio_mean']:13.3f} "
            f"{r['length_ratio_geo']:7.3f} {r['ref_energy_j']:9.0f} {r['ref_length_m']:7.1f} "
            f"{r['ref_steps']:7.1f}"
        )
    if args.json is not None:
        args.json.write_text(
            json.dumps({"seed": args.seed, "problems": args.problems, "rows": rows}, indent=2)
            + "\n"
        )


if __name__ == "__main__":
    main()
