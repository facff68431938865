"""Writing a lab run's outputs: ``results.json``, ``summary.md`` and the plots."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

from ferry_gcs.experiments import plots
from ferry_gcs.experiments.results import LabResults
from ferry_gcs.experiments.summary import summarise, window_title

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
    lines = [
        f"### {window_title(runs, rw)}, {window_title(trials, tw)}",
        "",
        "| algorithm | energy / Ref | length / Ref | overrun fraction | cost / Ref | "
        "Shannon eff. (last trial) | energy / best policy |",
        "|---|---|---|---|---|---|---|",
    ]
    for algo in body["algorithms"]:
        s = body["summary"][algo][runs][trials]
        eff = body["shannon_efficiency"][algo][runs]
        best = body["bounds"]["best_policy_ratio"]
        gap = s["energy_ratio"] / best if best and math.isfinite(best) else math.nan
        cost = body["cost_ratio"][algo][runs][trials]
        lines.append(
            f"| {algo} | {_fmt(s['energy_ratio'])} | {_fmt(s['length_ratio'])} | "
            f"{_fmt(s['overrun_fraction'])} | {_fmt(cost)} | {_fmt(eff)} | "
            f"{_fmt(gap, 2)} |"
        )
    return [*lines, ""]


def _exploit_table(body: dict[str, Any]) -> list[str]:
    lines = [
        "## Exploit: the learned mean policy after each run (no exploration, no learning)",
        "",
        "One tour per run on the run's problem, after its last trial: waypoints and power "
        "policy as learned, σ = 0, P_target at its truncated-normal mean power unless the "
        "lane's `exploit_power` is `mode` (docs/MODEL.md, Exploit mode).",
        "",
        "| algorithm | runs | energy / Ref | length / Ref | tours over d_max |",
        "|---|---|---|---|---|",
    ]
    for algo in body["algorithms"]:
        for runs, w in body["windows"]["runs"].items():
            x = body["exploit"][algo][runs]
            lines.append(
                f"| {algo} | {window_title(runs, w)} | {_fmt(x['energy_ratio'])} | "
                f"{_fmt(x['length_ratio'])} | {x['overruns']} / {x['tours']} |"
            )
    return [*lines, ""]


def _spread_and_metapolicy(body: dict[str, Any]) -> list[str]:
    rw, tw = body["windows"]["runs"]["late"], body["windows"]["trials"]["last21"]
    lines = [
        f"## Spread over experiments ({window_title('late', rw)}, {window_title('last21', tw)})",
        "",
        "Per-experiment means: std over the experiments [min, max].",
        "",
        "| algorithm | energy / Ref | overrun fraction |",
        "|---|---|---|",
    ]
    for algo in body["algorithms"]:
        sp = body["spread"][algo]
        e, o = sp["energy_ratio"], sp["overrun_fraction"]
        lines.append(
            f"| {algo} | ±{_fmt(e['std'])} [{_fmt(e['min'])}, {_fmt(e['max'])}] | "
            f"±{_fmt(o['std'])} [{_fmt(o['min'])}, {_fmt(o['max'])}] |"
        )
    lines.append("")
    if body["metapolicy"]:
        lines += [
            "## Learned metapolicy after the last run",
            "",
            "ΔP_target = tanh(w·s + b) crosses zero at s = −b/w (eq. 22: w = 1.70, "
            "crossing 0.947). 'shape' = the share of experiments with w > 0 and a "
            "crossing in [0.6, 1.1].",
            "",
            "| algorithm | shape | median crossing | median w | mean Θ |",
            "|---|---|---|---|---|",
        ]
        for algo, m in body["metapolicy"].items():
            z = m["zero_crossings"]
            theta = m["theta_meta_mean"][str(m["runs"][-1])]
            w = sorted(z["p_target_weight"])
            lines.append(
                f"| {algo} | {_fmt(z['p_target_shape'], 2)} | "
                f"{_fmt(z['p_target_crossing_median'])} | {_fmt(w[len(w) // 2], 2)} | "
                f"{[[round(v, 2) for v in r] for r in theta]} |"
            )
        lines.append("")
    return lines


def summary_markdown(body: dict[str, Any], command: str | None = None) -> str:
    """The tables of summary.md: every window, then the lower bounds."""
    b = body["bounds"]
    lines = [
        f"# {body['name']}: {body['experiments']} experiments × {body['runs']} runs × "
        f"{body['trials']} trials (seed {body['seed']})",
        "",
    ]
    if command:
        lines += [f"`{command}`", ""]
    lines += [
        "Ratios are means over experiments, runs and trials in the window of each trial's "
        "value over the Reference tour's on the same problem; cost = −r of eq. (7) (energy + "
        "overrun^ρ). Shannon efficiency = "
        "E_oracle / E_flown of each run's last trial (water-filling over its probe log). "
        "'energy / best policy' = the energy ratio over the best noise-free in-class "
        "policy's (exhaustive search, waypoint at the true node, d ≤ d_max).",
        "",
    ]
    for runs in body["windows"]["runs"]:
        for trials in body["windows"]["trials"]:
            lines += _window_table(body, runs, trials)
    lines += _exploit_table(body)
    lines += _spread_and_metapolicy(body)
    lines += [
        "## Lower bounds (share of the Reference tour energy)",
        "",
        "| bound | energy / Ref |",
        "|---|---|",
        f"| per bit, E ≥ req·N·ln2/(β·g_max) | {_fmt(b['per_bit_ratio'])} |",
        f"| flight time T = d_max/v | {_fmt(b['flight_time_ratio'])} |",
        f"| water-filling oracle on the Reference path | {_fmt(b['oracle_on_reference_ratio'])} |",
        f"| best noise-free policy in class ({b['best_policy_problems']} problems; "
        f"length {_fmt(b['best_policy_length_ratio'], 2)}× Ref) | "
        f"{_fmt(b['best_policy_ratio'])} |",
        "",
        f"Reference tour: {_fmt(b['reference_energy_j'], 0)} J, "
        f"{_fmt(b['reference_length_m'], 1)} m on average.",
        "",
    ]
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
