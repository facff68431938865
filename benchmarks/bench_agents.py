"""CPU of the agents alone: the paper's five algorithms' `Agent.propose` + `Agent.learn`.

The lab's trial step is the compiled kernel plus one Python `Agent` per lane; this times only the
agents, against the learning toy of the unit tests (``tests/unit/ferry_gcs/learning``: one node,
a plain-Python tour), so the kernel's share and its noise stay out. 25 experiments × 5 algorithms
= 125 agents, as in one job of the paper-scale run; each flies ``--trials`` trials of one run.
Prints the CPU per lane-trial and the sum of the final θ_p (equal sums: the same learning).

Compare two trees in one sitting, interleaved (the machine is shared):
``cd TREE && PYTHONPATH=TREE python benchmarks/bench_agents.py``.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests" / "unit" / "ferry_gcs" / "learning"))

import learning_toy as toy  # noqa: E402

from ferry_gcs.learning import LearnerConfig, make_agent  # noqa: E402

ALGORITHMS = ("reference", "half-power", "pgrl", "pgrl-mu", "autodetect")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--experiments", type=int, default=25)
    ap.add_argument("--trials", type=int, default=100)
    args = ap.parse_args()
    problem = toy.problem()
    agents = [
        make_agent(algo, LearnerConfig(), seed=1000 * e + i)
        for e in range(args.experiments)
        for i, algo in enumerate(ALGORITHMS)
    ]
    envs = [np.random.default_rng(i) for i in range(len(agents))]
    for agent in agents:
        agent.start_run(problem)
    cpu = 0.0
    for t in range(args.trials):
        for agent, env in zip(agents, envs, strict=True):
            c0 = time.process_time()
            proposal = agent.propose()
            cpu += time.process_time() - c0
            report = toy.fly(proposal, problem.d_max_m, t, rng=env)
            c0 = time.process_time()
            agent.learn(report)
            cpu += time.process_time() - c0
    lane_trials = args.trials * len(agents)
    theta_sum = float(np.sum([a.theta_power.sum() for a in agents]))
    print(f"{cpu / lane_trials * 1e6:.1f} µs CPU per lane-trial ({len(agents)} agents, "
          f"{args.trials} trials); sum of final θ_p {theta_sum!r}")  # fmt: skip


if __name__ == "__main__":
    main()
