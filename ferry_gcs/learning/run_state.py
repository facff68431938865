"""An `Agent`'s state within one run, as frozen records (the ``run`` of `Agent.state()`).

`RunState` is replaced, never mutated: every learning step returns a new one
(`RunState.evolve`: ``dataclasses.replace`` at half the cost). ``to_dict`` writes the keys and
values the checkpoint has always held (so existing checkpoints resume bit for bit),
``from_dict`` reads them back.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Any

from ferry_gcs.learning.records import ProblemInfo, Rows

__all__ = ["MuStep", "OpenMuStep", "PendingDraw", "RunState"]


def _floats(x: Any) -> tuple[float, ...]:
    return tuple(float(v) for v in x)


def _rows(x: Any) -> Rows:
    return tuple(_floats(row) for row in x)


@dataclass(frozen=True, slots=True, kw_only=True)
class PendingDraw:
    """The proposal drawn and not yet learned from (eq. 8)."""

    u_m: Rows
    """Flown waypoints u, tour order [m]."""
    grad_w: tuple[float, ...]
    """∇ log π(u | θ_w), flattened (x0, y0, x1, ...)."""

    def to_dict(self) -> dict[str, Any]:
        """JSON form."""
        return {"u_m": [list(r) for r in self.u_m], "grad_w": list(self.grad_w)}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> PendingDraw:
        """Inverse of ``to_dict``."""
        return cls(u_m=_rows(d["u_m"]), grad_w=tuple(d["grad_w"]))


@dataclass(frozen=True, slots=True, kw_only=True)
class OpenMuStep:
    """A μ-action taken and not yet credited (its metareward comes with the next reward)."""

    s_mu: float
    """The μ-state s_μ = d/d_max it was taken in."""
    u: Rows
    """The action per moved node (a metapolicy draw, or a PGRL step's direction)."""
    deltas: tuple[float, ...]
    """Autodetect's angles between the PGRL direction and the metapolicy's (§V-E)."""

    def to_dict(self) -> dict[str, Any]:
        """JSON form."""
        return {"s_mu": self.s_mu, "u": [list(r) for r in self.u], "deltas": list(self.deltas)}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> OpenMuStep:
        """Inverse of ``to_dict``."""
        return cls(s_mu=d["s_mu"], u=_rows(d["u"]), deltas=tuple(d["deltas"]))


@dataclass(frozen=True, slots=True, kw_only=True)
class MuStep:
    """One credited μ-step of the run's μ-trajectory (eq. 21's terms)."""

    s_mu: float
    u: Rows
    r_mu: float
    """Metareward r_μ = r − r_prev (eq. 20)."""

    def to_dict(self) -> dict[str, Any]:
        """JSON form."""
        return {"s_mu": self.s_mu, "u": [list(r) for r in self.u], "r_mu": self.r_mu}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> MuStep:
        """Inverse of ``to_dict``."""
        return cls(s_mu=d["s_mu"], u=_rows(d["u"]), r_mu=d["r_mu"])


@dataclass(frozen=True, slots=True, kw_only=True)
class RunState:
    """What an agent holds within one run (θ, the open epoch, the μ-trajectory)."""

    problem: ProblemInfo
    steering: bool
    """The metapolicy steers this run."""
    tau: float
    """Autodetect's τ for this problem."""
    trial: int
    """Trials learned from so far (aborted and discarded ones not counted)."""
    theta_w: Rows
    """θ_w, tour order [m]."""
    theta_p: Rows
    """θ_p per node, mission order: [P_target [-], R_T [dB]]."""
    epoch_w: tuple[tuple[float, ...], ...] = ()
    """The open epoch's waypoint eligibilities, one per trial."""
    epoch_p: tuple[Rows, ...] = ()
    """The open epoch's power eligibilities, one (n_nodes, 2) per trial."""
    epoch_r: tuple[float, ...] = ()
    """The open epoch's rewards."""
    pending: PendingDraw | None = None
    prev_reward: float | None = None
    open_step: OpenMuStep | None = None
    mu_steps: tuple[MuStep, ...] = ()
    scores: tuple[int, ...] = ()
    """Autodetect scores of the run."""
    recent: tuple[tuple[float, Rows], ...] = ()
    """The last learning tours (at most ``exploit_window``): (s_μ, θ_p flown), for the exploit
    tour's safety margin (`exploit.margined_power`)."""

    def evolve(self, **changes: Any) -> RunState:
        """``dataclasses.replace(self, **changes)``: a copy with ``changes`` applied.

        Every lane's agent makes two per trial (propose, learn), and ``replace`` costs twice
        this (it walks the fields' metadata and calls ``__init__`` by keyword); the class has
        no ``__post_init__``, so filling the slots directly builds the very same record.
        """
        if not changes.keys() <= _RUN_FIELD_SET:
            unknown = sorted(changes.keys() - _RUN_FIELD_SET)
            raise TypeError(f"RunState has no field(s) {', '.join(unknown)}")
        new = object.__new__(RunState)
        for name in _RUN_FIELDS:
            object.__setattr__(new, name, changes[name] if name in changes else getattr(self, name))
        return new

    def to_dict(self) -> dict[str, Any]:
        """JSON form (the checkpoint's ``agent.run``; ``problem`` last, as always)."""
        return {
            "steering": self.steering,
            "tau": self.tau,
            "trial": self.trial,
            "theta_w": [list(r) for r in self.theta_w],
            "theta_p": [list(r) for r in self.theta_p],
            "epoch_w": [list(g) for g in self.epoch_w],
            "epoch_p": [[list(n) for n in e] for e in self.epoch_p],
            "epoch_r": list(self.epoch_r),
            "pending": None if self.pending is None else self.pending.to_dict(),
            "prev_reward": self.prev_reward,
            "open_step": None if self.open_step is None else self.open_step.to_dict(),
            "mu_steps": [s.to_dict() for s in self.mu_steps],
            "scores": list(self.scores),
            "recent": [[s, [list(r) for r in tp]] for s, tp in self.recent],
            "problem": self.problem.to_dict(),
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> RunState:
        """Inverse of ``to_dict`` (also after a json round trip)."""
        return cls(
            problem=ProblemInfo.from_dict(d["problem"]),
            steering=d["steering"],
            tau=d["tau"],
            trial=d["trial"],
            theta_w=_rows(d["theta_w"]),
            theta_p=_rows(d["theta_p"]),
            epoch_w=tuple(tuple(g) for g in d["epoch_w"]),
            epoch_p=tuple(tuple(tuple(n) for n in e) for e in d["epoch_p"]),
            epoch_r=tuple(d["epoch_r"]),
            pending=None if d["pending"] is None else PendingDraw.from_dict(d["pending"]),
            prev_reward=d["prev_reward"],
            open_step=None if d["open_step"] is None else OpenMuStep.from_dict(d["open_step"]),
            mu_steps=tuple(MuStep.from_dict(s) for s in d["mu_steps"]),
            scores=tuple(d["scores"]),
            # A checkpoint written before the exploit margin existed kept no recent tours.
            recent=tuple((float(s), _rows(tp)) for s, tp in d.get("recent", ())),
        )


_RUN_FIELDS: tuple[str, ...] = tuple(f.name for f in fields(RunState))
_RUN_FIELD_SET = frozenset(_RUN_FIELDS)
