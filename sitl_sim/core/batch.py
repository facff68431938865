"""``fly_tours``: many tours at once, and the records they return.

Two implementations of one model. The numpy path is built only from ``start_tours``/
``step_tours`` (``tour.py``), the step API the SITL flies too: finished lanes are masked inside a
step and compacted out of the arrays every ``_COMPACT_EVERY`` steps once at most half the rows are
still flying, so a batch's cost follows its live lanes. The compiled path (``compiled.py``,
numba, the ``fast`` extra) flies whole tours lane by lane and is what ``fly_tours`` uses when
numba imports, ``jit`` is on (default: the environment variable ``FERRY_JIT``, read once at
import, is not ``"0"``) and every lane's generator has the same BitGenerator class; the numpy
path is its reference in the tests.
"""

from __future__ import annotations

import itertools
import os
from collections.abc import Sequence
from dataclasses import dataclass
from types import ModuleType
from typing import Any

import numpy as np
import numpy.typing as npt

from sitl_sim.core import radio
from sitl_sim.core import tour as _tour
from sitl_sim.core.field import FieldState
from sitl_sim.core.spec import World
from sitl_sim.core.tour import TourPlan, TourState

__all__ = [
    "DEFAULT_MAX_STEPS",
    "JIT_ENV",
    "TourBatch",
    "TourOutcome",
    "Trajectory",
    "compact",
    "compiled_available",
    "fly_tours",
]

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.intp]
BoolArray = npt.NDArray[np.bool_]

DEFAULT_MAX_STEPS = 200_000
"""Safety cap on steps per batch when ``max_steps`` is None (a lane that never reaches c)."""
_COMPACT_EVERY = 16
JIT_ENV = "FERRY_JIT"
"""Environment variable: ``"0"`` makes ``fly_tours`` use the numpy path even when numba imports."""
JIT_DEFAULT: bool = os.environ.get(JIT_ENV, "") != "0"
"""``FERRY_JIT``, read once when the module is imported: ``fly_tours``' default for ``jit``."""
_compiled: ModuleType | bool | None = False
"""``compiled`` once imported, None when numba is missing, False before the first try."""


def _compiled_module() -> ModuleType | None:
    # Imported on first use, not with the package: numba costs ~0.4 s to import, which the SITL
    # and the CLI (numpy path or no tours at all) should not pay.
    global _compiled
    if _compiled is False:
        try:
            from sitl_sim.core import compiled
        except ImportError:
            _compiled = None
        else:
            _compiled = compiled
    return _compiled if isinstance(_compiled, ModuleType) else None


def compiled_available(jit: bool | None = None) -> bool:
    """The compiled path would be used: numba imports and ``jit`` is on (default
    ``JIT_DEFAULT``: ``FERRY_JIT`` is not ``"0"``)."""
    return (JIT_DEFAULT if jit is None else jit) and _compiled_module() is not None


@dataclass(frozen=True, slots=True, kw_only=True)
class Trajectory:
    """One lane's per-step log (k steps; values after each step)."""

    time_s: FloatArray
    x_m: FloatArray
    y_m: FloatArray
    heading_rad: FloatArray
    """Course, clockwise from north [rad]."""
    roll_rad: FloatArray
    """Positive right wing down [rad]."""
    served_node: IntArray
    """Node served during the step, −1 = none."""
    power_w: FloatArray
    """Transmit power of the served node [W] (0 when none)."""
    probe_snr_db: FloatArray
    """(k, n) probe SNR of every node at P_max [dB]."""


@dataclass(frozen=True, slots=True, kw_only=True)
class TourOutcome:
    """One flown tour."""

    length_m: float
    duration_s: float
    steps: int
    energy_j: FloatArray
    """(n,) Σ P·Δt per world node [J]."""
    delivered_bits: FloatArray
    """(n,) data delivered per node [bit] (exactly req for every completed node)."""
    eligibility: FloatArray
    """(n, 2) Σ_k ∇ log π over the tour's draws w.r.t. [P_target, R_T], eq. (14)."""
    failsafe: bool
    aborted: bool
    """d_hardmax was exceeded, or the step cap was hit before reaching c."""
    reached_end: bool
    trajectory: Trajectory | None = None


@dataclass(frozen=True, slots=True, kw_only=True)
class TourBatch:
    """L flown tours; see :class:`TourOutcome` for the fields, here with a leading lane axis."""

    length_m: FloatArray
    duration_s: FloatArray
    steps: IntArray
    energy_j: FloatArray
    delivered_bits: FloatArray
    eligibility: FloatArray
    failsafe: BoolArray
    aborted: BoolArray
    reached_end: BoolArray
    trajectories: tuple[Trajectory, ...] | None = None

    def __len__(self) -> int:
        return len(self.length_m)

    def lane(self, i: int) -> TourOutcome:
        """Lane ``i`` as a :class:`TourOutcome`."""
        return TourOutcome(
            length_m=float(self.length_m[i]),
            duration_s=float(self.duration_s[i]),
            steps=int(self.steps[i]),
            energy_j=self.energy_j[i],
            delivered_bits=self.delivered_bits[i],
            eligibility=self.eligibility[i],
            failsafe=bool(self.failsafe[i]),
            aborted=bool(self.aborted[i]),
            reached_end=bool(self.reached_end[i]),
            trajectory=None if self.trajectories is None else self.trajectories[i],
        )


class _Results:
    """Output buffers indexed by original lane."""

    def __init__(self, n_lanes: int, n_nodes: int) -> None:
        self.length_m = np.zeros(n_lanes)
        self.steps = np.zeros(n_lanes, dtype=np.intp)
        self.energy_j = np.zeros((n_lanes, n_nodes))
        self.delivered_bits = np.zeros((n_lanes, n_nodes))
        self.eligibility = np.zeros((n_lanes, n_nodes, 2))
        self.failsafe = np.zeros(n_lanes, dtype=bool)
        self.aborted = np.zeros(n_lanes, dtype=bool)
        self.reached_end = np.zeros(n_lanes, dtype=bool)

    def store(self, state: TourState, rows: IntArray) -> None:
        idx = state.lane_index[rows]
        fs = state.field
        self.length_m[idx] = state.flown_m[rows]
        self.steps[idx] = state.steps[rows]
        self.energy_j[idx] = fs.energy_j[rows]
        self.delivered_bits[idx] = fs.delivered_bits[rows]
        self.eligibility[idx, :, 0] = fs.elig_p_target[rows]
        self.eligibility[idx, :, 1] = fs.elig_rt[rows]
        self.failsafe[idx] = fs.failsafe[rows]
        self.aborted[idx] = state.aborted[rows] | ~state.reached_end[rows]
        self.reached_end[idx] = state.reached_end[rows]


_SHARED = frozenset({"node_ids"})
"""Array fields that are not per lane (their length may equal L by coincidence)."""


def _take(obj: object, rows: IntArray, n_lanes: int) -> object:
    """Copy of a frozen lanes/state dataclass keeping ``rows`` of every per-lane array."""
    values = {}
    for name in obj.__dataclass_fields__:  # type: ignore[attr-defined]
        v = getattr(obj, name)
        if name in _SHARED:
            pass
        elif isinstance(v, np.ndarray) and v.ndim >= 1 and v.shape[0] == n_lanes:
            v = v[rows]
        elif hasattr(v, "__dataclass_fields__"):
            v = _take(v, rows, n_lanes)
        values[name] = v
    return type(obj)(**values)


def compact(state: TourState, rows: IntArray) -> TourState:
    """Keep only ``rows`` of a state (all per-lane arrays, constants alike); the caller keeps the
    same rows of its generators."""
    n_lanes = len(state.lane_index)
    out = _take(state, rows, n_lanes)
    assert isinstance(out, TourState) and isinstance(out.field, FieldState)
    return out


class _Recorder:
    def __init__(self) -> None:
        self.chunks: list[tuple[npt.NDArray[Any], ...]] = []
        """Per step: lane index, step, x, y, heading, roll, served node, power, probe SNR."""

    def add(self, s: TourState, live: BoolArray) -> None:
        rows = np.flatnonzero(live)
        f = s.field
        self.chunks.append(
            (
                s.lane_index[rows],
                s.steps[rows],
                s.x_m[rows],
                s.y_m[rows],
                s.heading_rad[rows],
                s.roll_rad[rows],
                f.served_node[rows],
                f.power_w[rows],
                f.probe_snr[rows],
            )
        )

    def trajectories(self, n_lanes: int, dt_s: float) -> tuple[Trajectory, ...]:
        cols = [np.concatenate(c) for c in zip(*self.chunks, strict=True)]
        order = np.argsort(cols[0], kind="stable")
        cols = [c[order] for c in cols]
        bounds = np.searchsorted(cols[0], np.arange(n_lanes + 1))
        out = []
        for i in range(n_lanes):
            s = slice(bounds[i], bounds[i + 1])
            out.append(
                Trajectory(
                    time_s=cols[1][s] * dt_s,
                    x_m=cols[2][s],
                    y_m=cols[3][s],
                    heading_rad=cols[4][s],
                    roll_rad=cols[5][s],
                    served_node=cols[6][s],
                    power_w=cols[7][s],
                    probe_snr_db=radio.snr_db(cols[8][s]),
                )
            )
        return tuple(out)


def fly_tours(
    worlds: Sequence[World],
    plans: Sequence[TourPlan],
    rngs: Sequence[np.random.Generator],
    *,
    record: bool = False,
    max_steps: int | None = None,
    jit: bool | None = None,
) -> TourBatch:
    """Fly L tours to completion (compiled lane by lane, or numpy vectorised over lanes).

    Parameters
    ----------
    worlds, plans, rngs : sequences of length L
        One per lane. Lane i draws only from ``rngs[i]``, so flying lanes together or one by one
        gives identical (``==``) results.
    record : bool
        Also return per-lane :class:`Trajectory` logs.
    max_steps : int, optional
        Stop after this many steps; unfinished lanes are marked aborted (default
        ``DEFAULT_MAX_STEPS``).
    jit : bool, optional
        Fly compiled when numba imports (True) or the numpy path (False); default
        ``JIT_DEFAULT`` (the ``FERRY_JIT`` environment variable when the module was imported).

    Returns
    -------
    TourBatch
        The same numbers from either path (module docstring), to ~1e-12 relative in the floats
        and exactly in the integers and flags.
    """
    cap = DEFAULT_MAX_STEPS if max_steps is None else int(max_steps)
    if rngs and len({type(r.bit_generator) for r in rngs}) == 1 and compiled_available(jit):
        return _fly_compiled(worlds, plans, rngs, record=record, cap=cap)
    return _fly_numpy(worlds, plans, rngs, record=record, cap=cap)


def _fly_compiled(
    worlds: Sequence[World],
    plans: Sequence[TourPlan],
    rngs: Sequence[np.random.Generator],
    *,
    record: bool,
    cap: int,
) -> TourBatch:
    compiled = _compiled_module()
    assert compiled is not None
    out = compiled.fly_lanes(worlds, plans, rngs, record=record, cap=cap)
    trajectories = None
    if record:
        trajectories = tuple(
            _trajectory(out.log[a:b], out.dt_s) for a, b in itertools.pairwise(out.log_offsets)
        )
    return TourBatch(
        length_m=out.length_m,
        duration_s=out.duration_s,
        steps=out.steps,
        energy_j=out.energy_j,
        delivered_bits=out.delivered_bits,
        eligibility=out.eligibility,
        failsafe=out.failsafe,
        aborted=out.aborted,
        reached_end=out.reached_end,
        trajectories=trajectories,
    )


def _trajectory(log: FloatArray, dt_s: float) -> Trajectory:
    """One lane's rows of the compiled log (column layout: ``compiled.FlownLanes.log``)."""
    return Trajectory(
        time_s=np.asarray(np.arange(1, len(log) + 1, dtype=np.intp) * dt_s, dtype=np.float64),
        x_m=log[:, 0].copy(),
        y_m=log[:, 1].copy(),
        heading_rad=log[:, 2].copy(),
        roll_rad=log[:, 3].copy(),
        served_node=log[:, 5].astype(np.intp),
        power_w=log[:, 4].copy(),
        probe_snr_db=log[:, 6:].copy(),
    )


def _fly_numpy(
    worlds: Sequence[World],
    plans: Sequence[TourPlan],
    rngs: Sequence[np.random.Generator],
    *,
    record: bool,
    cap: int,
) -> TourBatch:
    state = _tour.start_tours(worlds, plans, rngs)
    lane_rngs = tuple(rngs)
    n_lanes, n_nodes = state.field.remaining_bits.shape
    results = _Results(n_lanes, n_nodes)
    recorder = _Recorder() if record else None
    for k in range(cap):
        live = ~state.done
        n_live = int(np.count_nonzero(live))
        if n_live == 0:
            break
        if k % _COMPACT_EVERY == 0 and n_live <= len(live) // 2:
            results.store(state, np.flatnonzero(state.done))
            rows = np.flatnonzero(live)
            state = compact(state, rows)
            lane_rngs = tuple(lane_rngs[r] for r in rows)
            live = ~state.done
        state = _tour.step_tours(state, rngs=lane_rngs)
        if recorder is not None:
            recorder.add(state, live)
    results.store(state, np.arange(len(state.done)))
    dt_s = state.lanes.dt_s
    return TourBatch(
        length_m=results.length_m,
        duration_s=np.asarray(results.steps * dt_s, dtype=np.float64),
        steps=results.steps,
        energy_j=results.energy_j,
        delivered_bits=results.delivered_bits,
        eligibility=results.eligibility,
        failsafe=results.failsafe,
        aborted=results.aborted,
        reached_end=results.reached_end,
        trajectories=None if recorder is None else recorder.trajectories(n_lanes, dt_s),
    )
