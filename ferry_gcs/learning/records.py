"""What an Agent is told about a problem and what it reports back: pure, JSON-able data."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from enum import StrEnum
from typing import Any

import numpy as np

from ferry_gcs.learning.types import FloatArray

__all__ = [
    "Algorithm",
    "ProblemInfo",
    "Rows",
    "RunUpdate",
    "TrialUpdate",
    "observed_problem",
    "rows",
    "xy_pairs",
]

Rows = tuple[tuple[float, ...], ...]
"""A 2-D array as nested tuples of Python floats (JSON-able, exact under json round-trips)."""


def rows(a: FloatArray) -> Rows:
    """Nested tuples of floats from a 2-D array."""
    return tuple(map(tuple, np.atleast_2d(np.asarray(a, dtype=np.float64)).tolist()))


def xy_pairs(rows_m: Rows) -> tuple[tuple[float, float], ...]:
    """Waypoint rows as (x, y) pairs (the ``Proposal`` field's type)."""
    return tuple((x, y) for x, y in rows_m)


class Algorithm(StrEnum):
    """The algorithms of §VI (docs/MODEL.md 'Algorithms')."""

    REFERENCE = "reference"
    HALF_POWER = "half-power"
    PGRL = "pgrl"
    PGRL_MU = "pgrl-mu"
    AUTODETECT = "autodetect"
    TRANSFER = "transfer"


@dataclass(frozen=True, slots=True, kw_only=True)
class ProblemInfo:
    """What the operator (and so the learner) knows of one problem; one run flies it."""

    node_ids: tuple[str, ...]
    """Mission node order; power parameters and NodeReports follow it."""
    tour_order: tuple[int, ...]
    """Visiting order as indices into node_ids; waypoints follow it."""
    initial_waypoints_m: FloatArray
    """(len(tour_order), 2) initial θ_w in tour order: the assumed node positions [m, ENU]."""
    d_max_m: float
    """Soft maximum tour length d_max of eq. (7) [m]."""
    reference_energy_j: float
    """Total node energy of the problem's Reference tour [J]; scales Autodetect's τ."""
    node_weights: tuple[float, ...] | None = None
    """φ_j of eq. (7) per node in mission order; None = 1 for every node."""

    def __post_init__(self) -> None:
        wp = np.array(self.initial_waypoints_m, dtype=np.float64)
        object.__setattr__(self, "initial_waypoints_m", wp)
        if wp.shape != (len(self.tour_order), 2):
            raise ValueError(
                f"initial_waypoints_m has shape {wp.shape}, expected "
                f"({len(self.tour_order)}, 2) for the tour order"
            )
        if sorted(self.tour_order) != sorted(set(self.tour_order)) or not all(
            0 <= i < len(self.node_ids) for i in self.tour_order
        ):
            raise ValueError(f"tour_order {self.tour_order} is not a set of node indices")
        if not (math.isfinite(self.d_max_m) and self.d_max_m > 0.0):
            raise ValueError(f"d_max_m must be a positive number, got {self.d_max_m}")
        if not (math.isfinite(self.reference_energy_j) and self.reference_energy_j >= 0.0):
            raise ValueError(f"reference_energy_j must be ≥ 0, got {self.reference_energy_j}")
        if self.node_weights is not None:
            weights = tuple(float(w) for w in self.node_weights)
            if len(weights) != len(self.node_ids) or not all(
                math.isfinite(w) and w >= 0.0 for w in weights
            ):
                raise ValueError(
                    f"node_weights {self.node_weights} must be one finite φ_j ≥ 0 "
                    f"per node ({len(self.node_ids)})"
                )
            object.__setattr__(self, "node_weights", weights)

    @classmethod
    def at_assumed_positions(
        cls,
        *,
        node_ids: tuple[str, ...],
        tour_order: tuple[int, ...],
        assumed_positions_m: FloatArray,
        d_max_m: float,
        reference_energy_j: float,
        node_weights: tuple[float, ...] | None = None,
    ) -> ProblemInfo:
        """The problem with θ_w starting at the assumed node positions (given in node order),
        as the daemon (from a mission) and the lab (from a generated problem) both start."""
        assumed = np.asarray(assumed_positions_m, dtype=np.float64)
        return cls(
            node_ids=node_ids,
            tour_order=tour_order,
            initial_waypoints_m=assumed[list(tour_order)],
            d_max_m=d_max_m,
            reference_energy_j=reference_energy_j,
            node_weights=node_weights,
        )

    def to_dict(self) -> dict[str, Any]:
        """JSON-able form; `from_dict` inverts it exactly."""
        return {
            "node_ids": list(self.node_ids),
            "tour_order": list(self.tour_order),
            "initial_waypoints_m": [list(r) for r in rows(self.initial_waypoints_m)],
            "d_max_m": float(self.d_max_m),
            "reference_energy_j": float(self.reference_energy_j),
            "node_weights": None if self.node_weights is None else list(self.node_weights),
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> ProblemInfo:
        """Inverse of `to_dict`."""
        return cls(
            node_ids=tuple(d["node_ids"]),
            tour_order=tuple(int(i) for i in d["tour_order"]),
            initial_waypoints_m=np.array(d["initial_waypoints_m"], dtype=np.float64),
            d_max_m=float(d["d_max_m"]),
            reference_energy_j=float(d["reference_energy_j"]),
            node_weights=None if d.get("node_weights") is None else tuple(d["node_weights"]),
        )


@dataclass(frozen=True, slots=True, kw_only=True)
class TrialUpdate:
    """What one observed trial did to the learner (one line of trials.jsonl; `as_dict()`)."""

    run: int
    """1-based run number of this agent (runs of one experiment)."""
    trial: int
    """1-based trial number within the run (an aborted trial keeps its number for the retry)."""
    tour_id: int
    aborted: bool
    """The report was aborted: nothing was learned, the same proposal is to be flown again."""
    reward: float | None
    """r of eq. (7); None when aborted."""
    metareward: float | None
    """r_μ = r − r_prev of eq. (20) credited to the previous μ-step, if one was open."""
    epoch_step: bool
    """This trial completed an epoch and PGRL stepped (eq. 6)."""
    theta_waypoints_before_m: Rows
    theta_waypoints_after_m: Rows
    """θ_w in tour order [m] before and after this trial's update."""
    theta_power_before: Rows
    theta_power_after: Rows
    """θ_p per node (mission order): [P_target [-], R_T [dB]], before and after."""
    pgrl_power_step: Rows | None
    """Δ∇θ_p per node before projection (rows of zeros where the gradient was 0)."""
    meta_step: Rows | None
    """The applied metapolicy step per node before projection (length α_e each)."""
    scores: tuple[int, ...]
    """Autodetect scores recorded on this trial (one per node compared)."""
    quality: float
    """Smoothed metapolicy quality q (constant within a run)."""
    steering: bool
    """The metapolicy steers this run."""

    def as_dict(self) -> dict[str, Any]:
        """Plain dict of JSON types (tuples become lists under json.dumps)."""
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> TrialUpdate:
        """Inverse of `as_dict` (also after a json round-trip: lists become tuples again)."""
        rows_back = {k: _opt_rows(d[k]) for k in _TRIAL_ROWS}
        return cls(**{**d, **rows_back, "scores": tuple(d["scores"])})


@dataclass(frozen=True, slots=True, kw_only=True)
class RunUpdate:
    """What `Agent.end_run` did: the G(PO)MDP step of Θ and the quality smoothing."""

    run: int
    trials: int
    """Trials learned from in the run."""
    mu_steps: int
    """μ-steps with a metareward that entered eq. (21)."""
    theta_meta_before: Rows
    theta_meta_after: Rows
    """Θ (row 0 weights, row 1 biases; columns P_target, R_T) before and after."""
    run_quality: float
    """Mean Autodetect score of the run (0 with no scored comparison)."""
    n_scores: int
    quality: float
    """Smoothed quality after this run: q ← 0.9·q + 0.1·q_run."""

    def as_dict(self) -> dict[str, Any]:
        """Plain dict of JSON types."""
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> RunUpdate:
        """Inverse of `as_dict` (also after a json round-trip)."""
        return cls(
            **{
                **d,
                "theta_meta_before": _opt_rows(d["theta_meta_before"]),
                "theta_meta_after": _opt_rows(d["theta_meta_after"]),
            }
        )


_TRIAL_ROWS = (
    "theta_waypoints_before_m",
    "theta_waypoints_after_m",
    "theta_power_before",
    "theta_power_after",
    "pgrl_power_step",
    "meta_step",
)


def _opt_rows(x: Any) -> Any:
    """Nested lists back to `Rows` (None stays None); the values are kept as read."""
    return None if x is None else tuple(tuple(row) for row in x)


def observed_problem(problem: ProblemInfo, pending: bool, node_count: int) -> ProblemInfo:
    """The problem of an agent's open run, checked before ``observe`` learns from a report.

    Raises ``ValueError`` when no proposal is ``pending`` or the report's node count is not the
    problem's (shared by every agent kind, so they refuse the same misuse the same way).
    """
    if not pending:
        raise ValueError("observe() needs a pending proposal: call propose() first")
    if node_count != len(problem.node_ids):
        raise ValueError(f"report has {node_count} nodes, the problem {len(problem.node_ids)}")
    return problem
