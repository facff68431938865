"""Writing a lab run's outputs: ``results.json``, ``summary.md`` and the plots."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

from ferry_gcs.experiments import plots
from ferry_gcs.experiments.results import LabResults
from ferry_gcs.experiments.summary import summarise

__all__ = ["summary_markdown", "write_outputs"]


def _finite(x: Any) -> Any:
    """NaN/inf → None recursively: results.json stays strict JSON."""
    if isinstance(x, dict):
        return {k: _finite(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_finite(v) for v in x]
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x


def _fmt(x: float | None, digits: int = 3) -> str:
    return "–" if x is None or not math.isfinite(x) else f"{x:.{digits}f}"


def _window_table(body: dict[str, Any], runs: str, trials: str) -> list[str]:
    rw, tw = body["windows"]["runs"][runs], body["windows"]["trials"][trials]
    lines = [f"### runs {rw[0]}–{rw[1]} ({runs}), trials {tw[0]}–{tw[1]} ({trials})", "",
             "| algorithm | energy / Ref | length / Ref | overrun fraction | cost / Ref | "
             "Shannon eff. (last trial) | energy / best policy |",
             "|---|---|---|---|---|---|---|"]
    for algo in body["algorithms"]:
        s = body["summary"][algo][runs][trials]
        eff = body["shannon_efficiency"][algo][runs]
        best = body["bounds"]["best_policy_ratio"]
        gap = s["energy_ratio"] / best if best and math.isfinite(best) else math.nan
        cost = body["cost_ratio"][algo][runs][trials]
        lines.append(f"| {algo} | {_fmt(s['energy_ratio'])} | {_fmt(s['length_ratio'])} | "
                     f"{_fmt(s['overrun_fraction'])} | {_fmt(cost)} | {_fmt(eff)} | "
                     f"{_fmt(gap, 2)} |")
    return [*lines, ""]


def summary_markdown(body: dict[str, Any], command: str | None = None) -> str:
    """The tables of summary.md: every window, then the lower bounds."""
    b = body["bounds"]
    lines = [f"# {body['name']}: {body['experiments']} experiments × {body['runs']} runs × "
             f"{body['trials']} trials (seed {body['seed']})", ""]
    if command:
        lines += [f"`{command}`", ""]
    lines += ["Ratios are means over experiments, runs and trials in the window of each trial's "
              "value over the Reference tour's on the same problem; cost = −r of eq. (7) (energy + "
              "overrun^ρ). Shannon efficiency = "
              "E_oracle / E_flown of each run's last trial (water-filling over its probe log). "
              "'energy / best policy' = the energy ratio over the best noise-free in-class "
              "policy's (exhaustive search, waypoint at the true node, d ≤ d_max).", ""]
    for runs in body["windows"]["runs"]:
        for trials in body["windows"]["trials"]:
            lines += _window_table(body, runs, trials)
    lines += ["## Lower bounds (share of the Reference tour energy)", "",
              "| bound | energy / Ref |", "|---|---|",
              f"| per bit, E ≥ req·N·ln2/(β·g_max) | {_fmt(b['per_bit_ratio'])} |",
              f"| flight time T = d_max/v | {_fmt(b['flight_time_ratio'])} |",
              f"| water-filling oracle on the Reference path | "
              f"{_fmt(b['oracle_on_reference_ratio'])} |",
              f"| best noise-free policy in class ({b['best_policy_problems']} problems; "
              f"length {_fmt(b['best_policy_length_ratio'], 2)}× Ref) | "
              f"{_fmt(b['best_policy_ratio'])} |", "",
              f"Reference tour: {_fmt(b['reference_energy_j'], 0)} J, "
              f"{_fmt(b['reference_length_m'], 1)} m on average.", ""]
    return "\n".join(lines)


def write_outputs(lab: LabResults, out_dir: Path, *, command: str | None = None) -> dict[str, Any]:
    """Write results.json, summary.md and the PNGs into ``out_dir``; return the JSON body."""
    out_dir.mkdir(parents=True, exist_ok=True)
    body = summarise(lab)
    if command:
        body["command"] = command
    body["plots"] = [p.name for p in plots.plot_all(body, lab.samples, out_dir)]
    (out_dir / "results.json").write_text(json.dumps(_finite(body), indent=1) + "\n")
    (out_dir / "summary.md").write_text(summary_markdown(body, command))
    return body
