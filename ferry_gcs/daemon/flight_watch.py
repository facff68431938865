"""What the GCS itself saw of one flight: the autopilot's clock and speed around the tour's events.

``FlightWatch`` listens on the autopilot's link (as ``flight.HeartbeatWatch`` does) from the
start command of an attempt on, and keeps, in arrival order, every GLOBAL_POSITION_INT fix
(``time_boot_ms``, position, ground speed) and every tour event (MISSION_ITEM_REACHED,
MISSION_CURRENT). ``observation()`` turns that into the ``FlightObservation`` the plausibility
check compares the report with:

- the tour started at the tour's first item (ITEM_REACHED(a)); failing that event, before the
  aircraft was seen heading past a (MISSION_CURRENT or ITEM_REACHED of a later item) and after
  the start command;
- it ended at ITEM_REACHED(c), or at MISSION_CURRENT(c, COMPLETE); it cannot have ended before
  the aircraft was first seen heading for c;
- each event lies between the fix received just before it and the fix received just after it
  (the SITL sends an event before the pose of the same step; a real autopilot streams both).

``flown`` says whether the GCS saw the tour start and end at all: a report of a tour the GCS
did not see flown is refused (no replays of an earlier report, however relabelled).
"""

from __future__ import annotations

import itertools
import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

from ferry_gcs.daemon.plausibility import FlightObservation
from ferry_gcs.mavlink.messages import (
    GlobalPositionInt,
    Message,
    MissionCurrent,
    MissionItemReached,
)

if TYPE_CHECKING:
    from ferry_gcs.daemon.vehicle import Vehicle

__all__ = ["END_FIX_WAIT_S", "FlightWatch"]

END_FIX_WAIT_S = 2.0
"""How long the GCS waits for the first fix after the tour's end [s wall]."""
MISSION_STATE_ACTIVE = 3
MISSION_STATE_COMPLETE = 5
_EARTH_M = 6_371_000.0


@dataclass(frozen=True, slots=True)
class _Fix:
    t_s: float
    lat_e7: int
    lon_e7: int
    speed_mps: float


@dataclass(frozen=True, slots=True)
class _Event:
    reached: bool
    """MISSION_ITEM_REACHED (else MISSION_CURRENT)."""
    seq: int
    state: int
    """MISSION_CURRENT.mission_state (0 for MISSION_ITEM_REACHED)."""


class FlightWatch:
    """Fixes and tour events of the autopilot since ``start(first, last)``.

    Parameters
    ----------
    vehicle : Vehicle
        Its ``on_autopilot`` hands over the autopilot's messages; a vehicle without a link
        to hear them on (a scripted one) is not watched, and ``observation()`` is None.
    """

    def __init__(self, vehicle: Vehicle, clock: Callable[[], float] = time.monotonic) -> None:
        self._clock = clock
        self._vehicle = vehicle
        self._log: list[_Fix | _Event] = []
        self._first = self._last = -1
        self._before: _Fix | None = None
        self.attached = vehicle.on_autopilot(self._on_message)

    def start(self, first: int, last: int) -> None:
        """A new attempt's tour (items ``first`` .. ``last`` in the vehicle's seqs) starts now."""
        self._first, self._last = first, last
        fixes = [e for e in self._log if isinstance(e, _Fix)]
        self._before = fixes[-1] if fixes else self._before
        self._log = []

    def _on_message(self, msg: Message) -> None:
        if isinstance(msg, GlobalPositionInt):
            fix = _Fix(
                t_s=msg.time_boot_ms / 1000.0,
                lat_e7=msg.lat,
                lon_e7=msg.lon,
                speed_mps=math.hypot(msg.vx, msg.vy) / 100.0,
            )
            prev = self._last_fix()
            if prev is not None and fix.t_s < prev.t_s:
                # The autopilot's clock went back: it restarted; nothing before counts.
                self._log, self._before = [], None
            self._log.append(fix)
            if len(self._log) > 200_000:
                del self._log[:100_000]
        elif isinstance(msg, MissionItemReached):
            self._log.append(_Event(reached=True, seq=msg.seq, state=0))
        elif isinstance(msg, MissionCurrent):
            self._log.append(_Event(reached=False, seq=msg.seq, state=msg.mission_state))

    def _last_fix(self) -> _Fix | None:
        for e in reversed(self._log):
            if isinstance(e, _Fix):
                return e
        return self._before

    # -- reading ----------------------------------------------------------------------------
    def _index(self, pred: Callable[[_Event], bool], since: int = 0) -> int | None:
        for i in range(since, len(self._log)):
            e = self._log[i]
            if isinstance(e, _Event) and pred(e):
                return i
        return None

    def _fix_before(self, i: int) -> _Fix | None:
        for e in reversed(self._log[:i]):
            if isinstance(e, _Fix):
                return e
        return self._before

    def _fix_after(self, i: int) -> _Fix | None:
        for e in self._log[i + 1 :]:
            if isinstance(e, _Fix):
                return e
        return None

    def _markers(self) -> tuple[int | None, int | None, int | None, int | None]:
        """(a reached, first in-progress event, first event of c, c reached), log indices.

        In progress = an item of the tour reached, or MISSION_CURRENT ACTIVE past a: a
        MISSION_CURRENT of the previous, complete mission (still in the socket when the start
        command went out) does not count, and neither does anything of c before it.
        """
        first, last = self._first, self._last
        started = self._index(
            lambda e: (
                first <= e.seq <= last
                and (e.reached or (e.state == MISSION_STATE_ACTIVE and e.seq > first))
            )
        )
        if started is None:
            return None, None, None, None
        at_a = self._index(lambda e: e.reached and e.seq == first)
        to_c = self._index(
            lambda e: (
                e.seq == last
                and (e.reached or e.state in (MISSION_STATE_ACTIVE, MISSION_STATE_COMPLETE))
            ),
            since=started,
        )
        at_c = self._index(
            lambda e: e.seq == last and (e.reached or e.state == MISSION_STATE_COMPLETE),
            since=started,
        )
        return at_a, started, to_c, at_c

    @property
    def flown(self) -> bool:
        """The GCS saw the tour in progress and then reach c (True when nothing is watched)."""
        if not self.attached:
            return True
        _, started, _, at_c = self._markers()
        return started is not None and at_c is not None

    def await_end_fix(self, timeout_s: float = END_FIX_WAIT_S) -> None:
        """Read the link until a fix after the tour's end is in (or ``timeout_s`` passed).

        That fix bounds the flight from above; a vehicle streaming GLOBAL_POSITION_INT sends
        it within one stream interval. A vehicle that sent no fix at all is not waited for.
        """
        if not self.attached or not any(isinstance(e, _Fix) for e in self._log):
            return
        end_s = self._clock() + timeout_s
        while self._clock() < end_s:
            at_c = self._markers()[3]
            if at_c is None or self._fix_after(at_c) is not None:
                return
            self._vehicle.drain()
            time.sleep(0.02)

    def observation(self) -> FlightObservation | None:
        """The bounds the watched flight puts on the report (None: nothing watched)."""
        if not self.attached:
            return None
        at_a, started, to_c, at_c = self._markers()
        before_a = self._fix_before(at_a) if at_a is not None else self._before
        # Without a fix before the start: time_boot_ms counts from the autopilot's boot.
        start_lo_s = before_a.t_s if before_a is not None else 0.0
        start_hi = self._fix_after(started) if started is not None else None
        end_lo = (
            self._fix_before(at_c)
            if at_c is not None
            else self._fix_before(to_c)
            if to_c is not None
            else None
        )
        end_hi = self._fix_after(at_c) if at_c is not None else None
        min_s = end_lo.t_s - start_hi.t_s if end_lo is not None and start_hi is not None else None
        max_s = end_hi.t_s - start_lo_s if end_hi is not None else None
        lo_i = at_a if at_a is not None else (started or 0)
        hi_i = len(self._log) if at_c is None else at_c + 1
        window = [e for e in self._log[max(lo_i - 1, 0) : hi_i + 1] if isinstance(e, _Fix)]
        return FlightObservation(
            min_s=None if min_s is None else max(min_s, 0.0),
            max_s=max_s,
            max_speed_mps=_max_speed(window),
            fixes=len(window),
        )


def _max_speed(fixes: list[_Fix]) -> float | None:
    # The fixes' own ground speed, or the chord between two fixes over their time step.
    if not fixes:
        return None
    best = max(f.speed_mps for f in fixes)
    for a, b in itertools.pairwise(fixes):
        dt_s = b.t_s - a.t_s
        if dt_s <= 0:
            continue
        lat_rad = math.radians(a.lat_e7 * 1e-7)
        dy_m = math.radians((b.lat_e7 - a.lat_e7) * 1e-7) * _EARTH_M
        dx_m = math.radians((b.lon_e7 - a.lon_e7) * 1e-7) * _EARTH_M * math.cos(lat_rad)
        best = max(best, math.hypot(dx_m, dy_m) / dt_s)
    return best
