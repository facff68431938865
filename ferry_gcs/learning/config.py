"""Learner settings: the ``learner:`` section of a mission file, with the paper's defaults.

Every field has a default (docs/MODEL.md); a mission overrides any of them by name. The mission
loader (`ferry_gcs.config`) checks keys and types against these fields generically.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

from ferry_gcs.learning.learners.metalearner import STEP_RULES

__all__ = [
    "EXPLOIT_MARGIN_RULES",
    "EXPLOIT_POWER",
    "OLDER_STATE_VALUES",
    "PAPER_LITERAL",
    "LearnerConfig",
    "saved_config",
]

EXPLOIT_POWER: tuple[str, ...] = ("mean", "mode")
"""How an exploit tour's σ = 0 power stands for the learned noisy policy (`exploit.mean_policy`)."""

EXPLOIT_MARGIN_RULES: tuple[str, ...] = ("cheapest", "raise")
"""How the exploit margin reads the recent tours (`exploit.margined_power`)."""


@dataclass(frozen=True, slots=True, kw_only=True)
class LearnerConfig:
    """Hyperparameters of PGRL, the power policy, the metalearner and Autodetect."""

    trials_per_epoch: int = 4
    """Trials behind one PGRL gradient step (an epoch)."""
    waypoint_step_m: float = 0.5
    """α_w of eq. (6): step length over the whole waypoint vector [m]."""
    waypoint_step_decay: float = 1.0
    """α_w is multiplied by decay**trial (Fig. 5 uses 0.97); 1 = constant."""
    waypoint_sigma_m: float = 1.0
    """σ_w of eq. (8): waypoint exploration std [m]."""
    power_step: float = 0.3
    """α_e of eq. (6): step length over each node's [P_target, R_T] vector."""
    power_cliff_width: float = 0.5
    """Width w of the step that shrinks near the cliff: after a tour with s_μ = d/d_max < 1,
    every power step (PGRL's and the metapolicy's) has length α_e·clip((1 − s_μ)/w, floor, 1);
    0 = the constant α_e of the paper (docs/MODEL.md "A base power policy that can hold the
    cliff")."""
    power_cliff_floor: float = 0.1
    """The smallest share of α_e that the cliff rule leaves (so that θ_p still moves at d_max)."""
    transfer_cliff_width: float | None = 1.0
    """Transfer only: the cliff width w of its power steps (None = `power_cliff_width`). 1 makes
    each step α_e·(1 − s_μ), in proportion to the unused share of d_max: eq. 22 steers all
    nodes from trial 1, on three trials in four (docs/MODEL.md "Transfer that stays safe")."""
    power_sigma_frac: float = 0.2
    """σ of eq. (13): transmit-power exploration std, fraction of P_max."""
    power_phi_per_db: float = 1.0
    """φ of eq. (13): sigmoid steepness [1/dB]."""
    p_target_init_frac: float = 1.0
    """Initial P_target (fraction of P_max)."""
    rt_init_db: float = -10.0
    """Initial R_T [dB] (Transfer: `transfer_rt_init_db`). −10: the sigmoid's slope lies inside
    the probe-SNR range, so R_T has a score from the first tour (with the nodes'
    ``sigmoid_noise``; docs/MODEL.md "Eq. (13) with the noise scaled by the sigmoid", "R_T's
    start"); the paper's "R_T small", −30, is saturated over every probe SNR of a tour and
    behaves like Reference (docs/MODEL.md "Reward and policies"; `PAPER_LITERAL`)."""
    transfer_rt_init_db: float | None = -15.0
    """Transfer only: its initial R_T [dB] (None = `rt_init_db`). The transferred eq. 22 raises
    R_T from the first trial, on three trials in four, at every s_μ < 1.155; from −12 or −10 dB
    five-node tours overrun 10 % of the late trials (docs/MODEL.md "R_T's start")."""
    p_target_bounds: tuple[float, float] = (0.0, 1.0)
    """Projection bounds of P_target after every update."""
    rt_bounds_db: tuple[float, float] = (-40.0, 40.0)
    """Projection bounds of R_T [dB] after every update."""
    half_power_frac: float = 0.5
    """Fixed power of the Half-power algorithm (fraction of P_max)."""
    rho: float = 3.0
    """Exponent ρ of the overrun penalty in eq. (7)."""
    meta_sigma: float = 0.2
    """σ_μ of eq. (17)."""
    meta_step: float = 0.3
    """α_μ: step length of the metapolicy update after each run."""
    meta_step_rule: str = field(default="natural", metadata={"choices": STEP_RULES})
    """Θ's step rule (the paper states none; docs/MODEL.md "Θ's step rule"): ``natural`` = ĝ
    preconditioned by π_μ's Fisher information over the run's μ-states, ``plain`` = ĝ itself;
    either is applied normalised to length α_μ."""
    meta_fisher_ridge: float = 0.01
    """Ridge of the natural step: F_i + ridge·mean(diag F_i)·I per base parameter."""
    meta_step_normalised: bool = True
    """True: every μ-action is applied rescaled to length α_e (§V-D); False: as α_e·u_μ."""
    meta_rt_scale_db: float = 0.25
    """dB of R_T per unit of the μ-action's R_T component (1 = the paper's common length;
    0.25 keeps the transferred eq. 22, which raises R_T below s_μ = 1.155, from silencing
    five-node tours past d_max once R_T acts: docs/MODEL.md "Eq. (13) with the noise scaled by
    the sigmoid")."""
    meta_gamma: float = 0.25
    """γ of eq. (21)."""
    meta_window: int = 2
    """Sliding-window length n of §V-C2 (γ^n ≥ 0.05 > γ^(n+1))."""
    autodetect_tau: float | None = None
    """Metareward threshold τ, absolute; None = autodetect_tau_factor × Reference energy."""
    autodetect_tau_factor: float = 0.21
    """τ as a share of the problem's Reference tour energy (τ = 1000 ≈ 0.21 × 4700 in the paper)."""
    quality_smoothing: float = 0.9
    """Exponential smoothing of the Autodetect run quality across runs: q ← s·q + (1−s)·q_run."""
    quality_threshold: float = 0.0
    """The metapolicy steers only while the smoothed quality exceeds this."""
    transfer_freeze_on_quality_drop: bool = True
    """Transfer only: keep Θ (skip the run's G(PO)MDP step) when the run lowers the smoothed
    Autodetect quality q (docs/MODEL.md "Transfer that stays safe"); False = the paper's
    Autodetect, which keeps learning either way."""
    transfer_quality_init: float = 0.1
    """Initial quality of the transferred metapolicy (eq. 22), > threshold so it steers at once."""
    exploit_power: str = field(default="mean", metadata={"choices": EXPLOIT_POWER})
    """Power of an exploit tour (beyond the paper; docs/MODEL.md "Exploit mode"): ``mean`` = the
    expected transmit power of eq. (13)'s truncated normal at σ = `power_sigma_frac` (P_target
    replaced by that mean, R_T kept), ``mode`` = eq. (13) with σ = 0 (P_target as learned)."""
    exploit_margin: float | None = 0.0
    """Safety margin of an exploit tour, a share of d_max (beyond the paper; docs/MODEL.md
    "Exploit mode"): a recent learning tour (one of the run's last `exploit_window`) is close
    when it ended past (1 − margin)·d_max (0: past d_max itself); the exploit tour flies the
    cheapest recent tour that was not close and was more powerful than every one that was
    (`exploit_margin_rule` says whether it may also lower the mean policy;
    `exploit.margined_power`); None = the mean policy as learned."""
    exploit_window: int = 21
    """Learning tours the exploit margin is read from (the last ones of the run)."""
    exploit_margin_rule: str = field(default="cheapest", metadata={"choices": EXPLOIT_MARGIN_RULES})
    """How the margin uses the recent tours (docs/MODEL.md "The exploit tour's safety margin"):
    ``cheapest`` = fly the cheapest recent tour's power such that every recent tour at or above
    its level ended clear, lower or higher than the mean policy; ``raise`` = only raise the mean
    policy to that power, and only when a recent tour came close (the rule before session 6)."""

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            choices = f.metadata.get("choices")
            if choices is not None and getattr(self, f.name) not in choices:
                raise ValueError(
                    f"{f.name}: {getattr(self, f.name)!r} is not one of {', '.join(choices)}"
                )
        if self.power_cliff_width < 0.0:
            raise ValueError(f"power_cliff_width: must be ≥ 0, got {self.power_cliff_width}")
        if self.transfer_cliff_width is not None and self.transfer_cliff_width < 0.0:
            raise ValueError(
                f"transfer_cliff_width: must be ≥ 0 or null, got {self.transfer_cliff_width}"
            )
        if not 0.0 < self.power_cliff_floor <= 1.0:
            raise ValueError(f"power_cliff_floor: must be in (0, 1], got {self.power_cliff_floor}")
        if self.exploit_margin is not None and not 0.0 <= self.exploit_margin < 1.0:
            raise ValueError(
                f"exploit_margin: must be in [0, 1) or null, got {self.exploit_margin}"
            )
        if self.exploit_window < 1:
            raise ValueError(f"exploit_window: must be ≥ 1, got {self.exploit_window}")
        if self.meta_fisher_ridge < 0.0:
            raise ValueError(f"meta_fisher_ridge: must be ≥ 0, got {self.meta_fisher_ridge}")


PAPER_LITERAL: dict[str, Any] = {
    "meta_step_rule": "plain",
    "transfer_freeze_on_quality_drop": False,
    "power_cliff_width": 0.0,
    "rt_init_db": -30.0,
    "meta_rt_scale_db": 1.0,
    "transfer_cliff_width": None,
    "transfer_rt_init_db": None,
}
"""The LearnerConfig fields where the defaults depart from the paper-literal reading (the
session-2 defaults of docs/MODEL.md): ``dataclasses.replace(config, **PAPER_LITERAL)``. The
nodes' side (eq. 13's std not scaled by the sigmoid) is a radio setting:
``ferry_gcs.experiments.protocols.PAPER_RADIO``."""


OLDER_STATE_VALUES: dict[str, Any] = {
    "meta_step_rule": "plain",
    "meta_fisher_ridge": 0.01,
    "transfer_freeze_on_quality_drop": False,
    "exploit_power": "mode",
    "power_cliff_width": 0.0,
    "power_cliff_floor": 0.1,
    "transfer_cliff_width": None,
    "exploit_margin": None,
    "exploit_window": 21,
    "exploit_margin_rule": "raise",
    "transfer_rt_init_db": None,
}
"""For every field added after the first saved agent states (checkpoint.json of a run folder):
the value that does what the code did before the field existed. A checkpoint written then lacks
the field, and must resume and replay as it flew, not under today's default (a run folder of
the morning of 2026-12-18, flown before the cliff step, replayed with it and mismatched from its
fourth trial). Transfer took `power_cliff_width` before it had a width of its own (None), and
`rt_init_db` before its own R_T start (None). The ridge and the floor act only under the
natural rule and a cliff width > 0, the exploit window only with a margin, so their defaults
serve. A NEW FIELD goes here too (tests/unit/ferry_gcs/learning pins the set)."""


def saved_config(saved: dict[str, Any]) -> LearnerConfig:
    """The `LearnerConfig` of a saved agent state's ``config`` (JSON: lists for tuples).

    Fields the state lacks take `OLDER_STATE_VALUES`; ``ValueError`` names a field this
    version does not know (a state written by a newer ferry).
    """
    known = {f.name for f in dataclasses.fields(LearnerConfig)}
    unknown = sorted(set(saved) - known)
    if unknown:
        raise ValueError(
            f"saved learner settings {unknown} are unknown to this version"
            " (a newer ferry wrote them)"
        )
    values: dict[str, Any] = {
        k: tuple(v) if isinstance(v, list) else v
        for k, v in {**OLDER_STATE_VALUES, **saved}.items()
    }
    return LearnerConfig(**values)
