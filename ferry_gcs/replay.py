"""Replay a run folder: feed the logged tours through the same learner and check every update.

``replay_run(run_dir)`` rebuilds the agent from the run's seed and algorithm, and for each
record of trials.jsonl asks it to ``propose`` (must equal the logged proposal: the exploration
draws) and to ``observe`` the logged report (must equal the logged update: reward, θ before and
after, meta step, scores), comparing the JSON forms exactly — the learner is deterministic
and JSON round-trips floats bit for bit, so any difference is a real divergence. At the end the
agent state must equal the checkpoint's. ``rescore`` re-scores the logged tours under another
reward (d_max, ρ) of eq. (7); it changes no learning, it answers "what would this run have
scored".
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ferry_gcs.config import MissionSpec, load_mission
from ferry_gcs.config.problem import problem_info
from ferry_gcs.daemon.exploit import checkpoint_agent, checkpoint_config, exploit_agent
from ferry_gcs.daemon.plausibility import check_logged
from ferry_gcs.daemon.records import Checkpoint, ReferenceTour, TrialRecord, total_energy_j
from ferry_gcs.daemon.service import refeed_trial
from ferry_gcs.daemon.store import MISSION, RunStore
from ferry_gcs.errors import ConfigError
from ferry_gcs.learning import Agent, LearnerConfig, make_agent, tour_reward
from ferry_gcs.learning.exploit import ExploitAgent

__all__ = ["ReplayResult", "Rescored", "parse_rescore", "replay_run", "rescore"]


@dataclass(frozen=True, slots=True, kw_only=True)
class ReplayResult:
    """What a replay found."""

    trials: int
    """Trials replayed."""
    mismatches: tuple[str, ...]
    """One line per divergence (empty: every update reproduced exactly)."""
    final_state_matches: bool | None
    """Agent state after the replay == the checkpoint's (None without a checkpoint)."""
    records: tuple[TrialRecord, ...]
    reference: ReferenceTour
    mission: MissionSpec
    settings_note: str | None = None
    """Where the run's learner settings differ from what its mission.yaml gives today."""

    @property
    def ok(self) -> bool:
        """Everything reproduced."""
        return not self.mismatches and self.final_state_matches is not False


def _norm(x: Any) -> Any:
    return json.loads(json.dumps(x))


def _first_difference(a: Any, b: Any, path: str = "") -> str:
    """The dotted path of the first place two JSON values differ."""
    if isinstance(a, dict) and isinstance(b, dict):
        for k in sorted(set(a) | set(b)):
            if a.get(k) != b.get(k):
                return _first_difference(a.get(k), b.get(k), f"{path}.{k}" if path else k)
    if isinstance(a, list) and isinstance(b, list) and len(a) == len(b):
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            if x != y:
                return _first_difference(x, y, f"{path}[{i}]")
    return f"{path}: logged {b!r}, replayed {a!r}"


def replay_run(run_dir: Path) -> ReplayResult:
    """Re-run the learner over ``run_dir``'s trials.jsonl and compare every update."""
    store = RunStore(run_dir)
    seeds = store.seeds()
    reference = store.reference()
    if reference is None:
        ref = store.file("reference.json")
        raise ConfigError(f"{ref}: missing: the run flew no Reference tour")
    mission = load_mission(store.file(MISSION))
    records = store.trials()
    check_logged(store.path, reference, records, n_nodes=len(mission.nodes))
    cp = store.checkpoint()
    config, settings_note = run_learner_config(store, mission, cp)
    agent: Agent | ExploitAgent
    if seeds.get("exploit") is not None:  # an exploit run: the policy it flew, learning nothing
        agent = exploit_agent(seeds["exploit"], config)
    else:
        agent = make_agent(str(seeds["algorithm"]), config, seed=int(seeds["gcs"]))
    agent.start_run(
        problem_info(
            mission, d_max_m=float(reference.d_max_m), reference_energy_j=float(reference.energy_j)
        )
    )
    bad: list[str] = []
    for rec in records:
        logged = rec.to_dict()
        proposal, update = refeed_trial(agent, rec)
        if proposal != logged["proposal"]:
            bad.append(
                f"trial {rec.trial + 1}: proposal: "
                + _first_difference(proposal, logged["proposal"])
            )
        if update != logged["update"]:
            bad.append(
                f"trial {rec.trial + 1}: update: " + _first_difference(update, logged["update"])
            )
    matches: bool | None = None
    if cp is not None:
        if cp.run_ended:
            run_update = _norm(agent.end_run().as_dict())
            logged_end = None if cp.run_update is None else _norm(cp.run_update.as_dict())
            if run_update != logged_end:
                bad.append("end of run: " + _first_difference(run_update, logged_end))
        # Through this version's reader, so settings an older state lacks compare as they flew.
        saved = _norm(checkpoint_agent(store, cp).state())
        matches = _norm(agent.state()) == saved and int(cp.trials_done) == len(records)
    return ReplayResult(
        trials=len(records),
        mismatches=tuple(bad),
        final_state_matches=matches,
        records=tuple(records),
        reference=reference,
        mission=mission,
        settings_note=settings_note,
    )


def run_learner_config(
    store: RunStore, mission: MissionSpec, cp: Checkpoint | None
) -> tuple[LearnerConfig, str | None]:
    """The learner settings ``store``'s run flew with, and a note when today's would differ.

    The checkpoint's agent state holds every setting as it flew (an older one lacks the newer
    settings, and `saved_config` gives what they did then); the run's mission.yaml alone would
    take today's defaults for what it leaves out. Without a checkpoint: the mission's.
    """
    if cp is None:
        return mission.learner, None
    config = checkpoint_config(store, cp)
    today, flown = dataclasses.asdict(mission.learner), dataclasses.asdict(config)
    changed = [f"{k} {flown[k]!r} (today {today[k]!r})" for k in today if today[k] != flown[k]]
    note = None
    if changed:
        note = (
            "learner settings as the run flew them (checkpoint.json), not as "
            f"{MISSION} with today's defaults: " + ", ".join(changed)
        )
    return config, note


@dataclass(frozen=True, slots=True, kw_only=True)
class Rescored:
    """The logged tours under another reward."""

    d_max_m: float
    rho: float
    rewards: tuple[float, ...]
    overruns: int


def parse_rescore(text: str, *, d_max_m: float, rho: float) -> tuple[float, float]:
    """``d_max=…,rho=…`` (either may be left out: the run's own value stays)."""
    for part in filter(None, (p.strip() for p in text.split(","))):
        key, sep, value = part.partition("=")
        if not sep or key.strip() not in ("d_max", "rho"):
            raise ConfigError(f"--rescore: {part!r}: expected d_max=METRES or rho=NUMBER")
        try:
            number = float(value)
        except ValueError:
            raise ConfigError(f"--rescore: {key.strip()}: {value!r} is not a number") from None
        if not number > 0:
            raise ConfigError(f"--rescore: {key.strip()}: must be > 0, got {number}")
        if key.strip() == "d_max":
            d_max_m = number
        else:
            rho = number
    return d_max_m, rho


def rescore(records: Sequence[TrialRecord], *, d_max_m: float, rho: float) -> Rescored:
    """Eq. (7) for every logged tour under (d_max_m, ρ)."""
    reports = [r.report for r in records]
    return Rescored(
        d_max_m=d_max_m,
        rho=rho,
        rewards=tuple(tour_reward(rep, d_max_m, rho=rho) for rep in reports),
        overruns=sum(rep.length_m > d_max_m for rep in reports),
    )


def energy_ratios(records: Sequence[TrialRecord], reference: ReferenceTour) -> list[float]:
    """Σ E_j / the Reference's per logged tour."""
    return [total_energy_j(r.report) / reference.energy_j for r in records]
