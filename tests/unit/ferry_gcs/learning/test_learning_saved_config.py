"""Saved agent states keep the settings they flew with, whatever today's defaults are."""

from __future__ import annotations

import dataclasses

import pytest

from ferry_gcs.learning import Agent, LearnerConfig, make_agent
from ferry_gcs.learning.config import OLDER_STATE_VALUES, saved_config
from ferry_gcs.learning.exploit import ExploitAgent

FIRST_STATE_FIELDS = {
    "autodetect_tau",
    "autodetect_tau_factor",
    "half_power_frac",
    "meta_gamma",
    "meta_rt_scale_db",
    "meta_sigma",
    "meta_step",
    "meta_step_normalised",
    "meta_window",
    "p_target_bounds",
    "p_target_init_frac",
    "power_phi_per_db",
    "power_sigma_frac",
    "power_step",
    "quality_smoothing",
    "quality_threshold",
    "rho",
    "rt_bounds_db",
    "rt_init_db",
    "transfer_quality_init",
    "trials_per_epoch",
    "waypoint_sigma_m",
    "waypoint_step_decay",
    "waypoint_step_m",
}
"""The settings every saved state has held since the first (2026-12-12)."""


def test_every_later_setting_says_what_older_states_meant() -> None:
    """A new LearnerConfig field must name, in OLDER_STATE_VALUES, what a state without it did
    (else an old run folder resumes and replays under today's default, not as it flew)."""
    names = {f.name for f in dataclasses.fields(LearnerConfig)}
    assert names - FIRST_STATE_FIELDS == set(OLDER_STATE_VALUES)
    assert not FIRST_STATE_FIELDS & set(OLDER_STATE_VALUES)
    LearnerConfig(**OLDER_STATE_VALUES)  # the values are valid settings


def test_an_older_state_restores_with_the_older_behaviour() -> None:
    state = make_agent("autodetect", LearnerConfig(), seed=3).state()
    for name in OLDER_STATE_VALUES:
        del state["config"][name]
    agent = Agent.from_state(state)
    assert agent.config == dataclasses.replace(LearnerConfig(), **OLDER_STATE_VALUES)
    assert agent.config.power_cliff_width == 0.0 and agent.config.meta_step_rule == "plain"
    # Today's state round-trips unchanged.
    fresh = make_agent("autodetect", LearnerConfig(rho=2.5), seed=3)
    assert Agent.from_state(fresh.state()).config == fresh.config


def test_an_older_exploit_state_flies_the_mode() -> None:
    agent = ExploitAgent(
        "pgrl",
        LearnerConfig(),
        theta_waypoints_m=[[0.0, 0.0]],
        theta_power=[[0.5, -10.0]],
        theta_meta=[[0.0, 0.0], [0.0, 0.0]],
    )
    state = agent.state()
    del state["config"]["exploit_power"]
    assert ExploitAgent.from_state(state).config.exploit_power == "mode"


def test_a_setting_from_a_newer_version_is_named() -> None:
    saved = dataclasses.asdict(LearnerConfig()) | {"warp_factor": 9}
    with pytest.raises(ValueError, match=r"\['warp_factor'\] are unknown to this version"):
        saved_config(saved)
