"""The paper's three experiment protocols (§VI): which problems, which algorithms, which settings.

An experiment = runs on fresh random problems of one preset, each run = trials with the base
policies re-initialised and the metapolicy kept; the metapolicy is re-initialised per experiment
(by making fresh agents). The protocols differ only in the preset, the algorithms compared and the
learner settings.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

from ferry_gcs.learning import LearnerConfig
from ferry_gcs.learning.config import PAPER_LITERAL
from ferry_gcs.learning.records import Algorithm
from sitl_sim.core import RadioSpec

__all__ = [
    "ALGORITHM_ORDER",
    "PAPER_RADIO",
    "PROTOCOLS",
    "VARIANTS",
    "VARIANT_RADIO",
    "Protocol",
    "lane_config",
    "lane_radio",
    "paper_radio",
    "protocol",
    "split_variant",
]

ALGORITHM_ORDER: tuple[str, ...] = tuple(a.value for a in Algorithm)
"""Every algorithm's fixed index for seeding: an algorithm's streams do not depend on which
other algorithms an experiment compares."""


VARIANTS: dict[str, dict[str, Any]] = {
    "plain": {"meta_step_rule": "plain"},
    "paper": dict(PAPER_LITERAL),
}
"""Algorithm variants the lab can fly beside the protocol's own lanes: ``ALGO/VARIANT`` flies
ALGO with these LearnerConfig fields replaced (``plain``: Θ's plain normalised step;
``paper``: the paper-literal configuration, `PAPER_LITERAL`, and its nodes the paper-literal
eq. (13), `VARIANT_RADIO`). A variant lane uses its base algorithm's seeds: the same problems,
the same first draws (a paired comparison)."""


PAPER_RADIO: dict[str, Any] = {"sigmoid_noise": False}
"""The RadioSpec fields where the default departs from the paper-literal eq. (13) (the nodes'
side of `PAPER_LITERAL`): ``dataclasses.replace(radio, **PAPER_RADIO)``."""

VARIANT_RADIO: dict[str, dict[str, Any]] = {"plain": {}, "paper": dict(PAPER_RADIO)}
"""The radio each variant's lanes fly (replaced in the problem's world for that lane only)."""


def paper_radio(radio: RadioSpec | None) -> RadioSpec:
    """``radio`` (None: ``RadioSpec()``) with the paper-literal eq. (13) (`PAPER_RADIO`)."""
    return dataclasses.replace(RadioSpec() if radio is None else radio, **PAPER_RADIO)


def lane_radio(radio: RadioSpec, name: str) -> RadioSpec:
    """The radio of one lane: the problem's, with its variant's fields replaced (the same
    object when nothing changes)."""
    _, variant = split_variant(name)
    changes = {} if variant is None else VARIANT_RADIO[variant]
    if all(getattr(radio, k) == v for k, v in changes.items()):
        return radio
    return dataclasses.replace(radio, **changes)


def split_variant(name: str) -> tuple[str, str | None]:
    """``"pgrl-mu/plain"`` → ``("pgrl-mu", "plain")``; ``"pgrl"`` → ``("pgrl", None)``."""
    base, sep, variant = name.partition("/")
    if not sep:
        return name, None
    if variant not in VARIANTS:
        raise ValueError(f"unknown variant {variant!r} in {name!r}; one of {', '.join(VARIANTS)}")
    return base, variant


def lane_config(config: LearnerConfig, name: str) -> LearnerConfig:
    """The LearnerConfig of one lane: the protocol's, with its variant's fields replaced."""
    _, variant = split_variant(name)
    return config if variant is None else dataclasses.replace(config, **VARIANTS[variant])


@dataclass(frozen=True, slots=True, kw_only=True)
class Protocol:
    """One named experiment of the paper."""

    name: str
    figure: str
    """The paper's figure(s) it reproduces."""
    preset: str
    """Problem preset of ``sitl_sim.core.problems`` (single-node, five-node)."""
    algorithms: tuple[str, ...]
    """Algorithms compared; ``reference`` first (every ratio is taken against it)."""
    config: LearnerConfig
    default_trials: int
    """Trials per run when --trials is not given."""
    reference_factor: float = 2.0
    """d_max = this × the problem's Reference tour length (docs/MODEL.md "Problems")."""
    radio: RadioSpec | None = None
    """The radio of every problem's world (None: the preset's, i.e. ``RadioSpec()``); e.g.
    ``RadioSpec(truncated_eligibility=False)`` for eq. (14) as printed."""


PROTOCOLS: dict[str, Protocol] = {
    p.name: p
    for p in (
        Protocol(
            name="single-node",
            figure="Figs. 2-4",
            preset="single-node",
            # cma-es beside the paper's five: the black-box baseline under the same tour budget.
            algorithms=("reference", "half-power", "pgrl", "pgrl-mu", "autodetect", "cma-es"),
            config=LearnerConfig(),
            default_trials=100,
        ),
        Protocol(
            name="learning-rate",
            figure="Fig. 5",
            preset="single-node",
            algorithms=("reference", "pgrl", "pgrl-mu", "autodetect"),
            # §VI-B: α_w = 0.97^trial (so 1 m at the first trial) and α_e = 1.
            config=LearnerConfig(waypoint_step_m=1.0, waypoint_step_decay=0.97, power_step=1.0),
            default_trials=100,
        ),
        Protocol(
            name="transfer",
            figure="Fig. 6",
            preset="five-node",
            algorithms=("reference", "half-power", "pgrl", "transfer"),
            config=LearnerConfig(),
            default_trials=200,
        ),
    )
}


def protocol(name: str, **config_overrides: Any) -> Protocol:
    """The protocol ``name``, optionally with some LearnerConfig fields replaced."""
    try:
        base = PROTOCOLS[name]
    except KeyError:
        raise ValueError(f"unknown experiment {name!r}; one of {', '.join(PROTOCOLS)}") from None
    if not config_overrides:
        return base
    return dataclasses.replace(base, config=dataclasses.replace(base.config, **config_overrides))
