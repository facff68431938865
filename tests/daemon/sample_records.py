"""Small but complete run-folder records for the store's tests (every field a real value)."""

from __future__ import annotations

import math
from typing import Any

from ferry_gcs.daemon.records import (
    CHECKPOINT_VERSION,
    Checkpoint,
    PushedParams,
    TrialRecord,
    TrialSummary,
)
from ferry_gcs.learning import NodeReport, PowerParams, Proposal, TourReport, TrialUpdate


def sample_record(trial: int, *, length_m: float = 61.5, rt_db: float = -30.0) -> TrialRecord:
    """Trial ``trial`` of a one-node run: a flown tour of ``length_m`` with R_T = ``rt_db``."""
    wp = ((10.0, 20.0),)
    node = NodeReport(energy_j=4000.0, delivered_bits=20.0, req_bits=20.0, eligibility=(0.5, -0.25))
    report = TourReport(
        tour_id=trial, length_m=length_m, duration_s=length_m / 18.0, failsafe=False, nodes=(node,)
    )
    update = TrialUpdate(
        run=1,
        trial=trial + 1,
        tour_id=trial,
        aborted=False,
        reward=-4000.0,
        metareward=None,
        epoch_step=False,
        theta_waypoints_before_m=wp,
        theta_waypoints_after_m=wp,
        theta_power_before=((1.0, rt_db),),
        theta_power_after=((1.0, rt_db),),
        pgrl_power_step=None,
        meta_step=None,
        scores=(),
        quality=0.0,
        steering=False,
    )
    return TrialRecord(
        trial=trial,
        tour_id=trial,
        attempts=1,
        theta_waypoints_before_m=wp,
        proposal=Proposal(
            waypoints_m=wp, power=(PowerParams(p_target_frac=1.0, rt_db=rt_db, sigma_frac=0.2),)
        ),
        setup={"tour_id": trial, "waypoints_m": [[10.0, 20.0]]},
        pushed=PushedParams(nodes={"25": {"P_TARGET": 1.0}}, radio={"TOUR_ID": float(trial)}),
        report=report,
        update=update,
        theta_waypoints_after_m=wp,
        theta_meta=((0.0, 0.0),) * 2,
        quality=0.0,
        summary=TrialSummary(
            trial=trial,
            energy_j=4000.0,
            length_m=length_m,
            energy_ratio=1.0,
            length_ratio=1.0,
            overrun=False,
            reward=math.nan,
            attempts=1,
        ),
        wall_s=(1.0e9, 1.0e9 + 3.0),
        ended_by="complete",
    )


def sample_checkpoint(trials_done: int, agent: dict[str, Any] | None = None) -> Checkpoint:
    """A checkpoint after ``trials_done`` trials holding ``agent`` as the agent state."""
    return Checkpoint(
        version=CHECKPOINT_VERSION,
        algorithm="pgrl",
        trials_done=trials_done,
        run_ended=False,
        d_max_m=120.0,
        agent=agent or {},
        run_update=None,
    )
