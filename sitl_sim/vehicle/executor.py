"""Flying a stored mission item by item (AUTO mode), one simulated step at a time, sans-I/O.

Items are flown with ``navigator`` (the core guidance primitives). NAV_LOITER_UNLIM is left only
when released (``release``): by the ferry radio when its node's data are in, or by an external
DO_SET_MISSION_CURRENT. After the last item the aircraft circles home.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

from sitl_sim.core.spec import AircraftSpec
from sitl_sim.vehicle.geo import Origin
from sitl_sim.vehicle.mission_items import CMD, MissionItem
from sitl_sim.vehicle.navigator import Pose, circle_step, goto_step

__all__ = ["Executor", "StepEvents"]


@dataclass(slots=True)
class StepEvents:
    """What one step changed: items completed (MISSION_ITEM_REACHED) and the mission finishing."""

    reached: list[int] = field(default_factory=list)
    finished: bool = False


class Executor:
    """The AUTO-mode sequencer over a stored mission.

    Parameters
    ----------
    items : tuple of MissionItem
        The mission, item 0 = home.
    origin : Origin
        ENU frame of the item positions.
    spec : AircraftSpec
        Δt, ω, acceptance radius.
    """

    def __init__(
        self,
        items: tuple[MissionItem, ...],
        origin: Origin,
        spec: AircraftSpec,
        *,
        start_seq: int = 1,
        shown_seq: int | None = None,
        loiter_widen: float = 1.0,
    ) -> None:
        self.items = items
        self._origin = origin
        self._spec = spec
        self.seq = start_seq
        self.finished = len(items) <= start_seq
        self.shown_seq = shown_seq
        """MISSION_CURRENT.seq while nothing was set or flown since the mission arrived
        (ArduPlane keeps the old mission's current index across an upload); None: ``seq``."""
        self._progress = 0.0
        """Turned angle [rad] (LOITER_TURNS) or time on the circle [s] (LOITER_TIME)."""
        self._flown_seq = -1
        """Item the last step flew; a change resets the pose's per-leg latches."""
        self._widen = loiter_widen
        """Loiter circles are flown at this many times their radius (a real airframe's wider
        circle: ArduPlane 4.6.2 flew a commanded 51 m on 75.7 m, × 1.47)."""

    @property
    def current(self) -> int:
        """MISSION_CURRENT.seq: the item flown to now, the last item once complete."""
        if self.shown_seq is not None:
            return self.shown_seq
        return min(self.seq, max(len(self.items) - 1, 0))

    def position_m(self, item: MissionItem, pose: Pose) -> tuple[float, float]:
        """Local position of an item; lat = lon = 0 means "here" (ArduPilot)."""
        if item.x == 0 and item.y == 0:
            return pose.x_m, pose.y_m
        return self._origin.from_e7(item.x, item.y)

    def set_current(self, seq: int) -> None:
        """Jump to item ``seq`` (DO_SET_MISSION_CURRENT / release of a loiter)."""
        self.seq = seq
        self.shown_seq = None
        self.finished = seq >= len(self.items)
        self._progress = 0.0

    def release(self) -> int:
        """Leave the current item for the next; returns the released seq."""
        done = self.seq
        self.set_current(self.seq + 1)
        return done

    def step(self, pose: Pose, home_m: tuple[float, float]) -> tuple[Pose, StepEvents]:
        """One Δt of flight; instantaneous items (DO_*, TAKEOFF) complete in the same step."""
        events = StepEvents()
        for _ in range(len(self.items) + 1):
            if self.finished:
                return self._circle_home(pose, home_m), events
            item = self.items[self.seq]
            instant, pose = self._instant(item, pose)
            if not instant:
                break
            events.reached.append(self.release())
            events.finished = self.finished
        pose, done = self._fly(self.items[self.seq], pose, home_m)
        if done:
            events.reached.append(self.release())
            events.finished = self.finished
        return pose, events

    def _circle_home(self, pose: Pose, home_m: tuple[float, float]) -> Pose:
        return circle_step(
            pose,
            home_m,
            self._spec.turn_radius_m,
            clockwise=self._spec.loiter_clockwise,
            spec=self._spec,
        )

    def _instant(self, item: MissionItem, pose: Pose) -> tuple[bool, Pose]:
        if item.command == CMD.DO_CHANGE_SPEED:
            if item.param2 > 0.0:
                pose = replace(pose, speed_mps=float(item.param2))
            return True, pose
        # The aircraft is always airborne at its altitude: a takeoff is done at once.
        return item.command == CMD.NAV_TAKEOFF, pose

    def _fly(self, item: MissionItem, pose: Pose, home_m: tuple[float, float]) -> tuple[Pose, bool]:
        spec = self._spec
        if self.seq != self._flown_seq:
            # A new leg (release, waypoint reached, set current): as the core's release, the
            # on-circle latch and the end-point guard start afresh, so loiter -> loiter works.
            self._flown_seq = self.seq
            pose = replace(pose, on_circle=False, guard=False)
        if item.command == CMD.NAV_RETURN_TO_LAUNCH:
            pose, _ = goto_step(pose, home_m, spec, acceptance_m=spec.acceptance_radius_m)
            return pose, False  # RTL ends circling home; it never completes by itself
        target = self.position_m(item, pose)
        if item.command == CMD.NAV_WAYPOINT:
            acceptance_m = max(float(item.param2), spec.acceptance_radius_m)
            return goto_step(pose, target, spec, acceptance_m=acceptance_m)
        radius_m = (float(item.param3) if item.param3 != 0.0 else spec.turn_radius_m) * self._widen
        clockwise = item.param3 > 0.0 if item.param3 != 0.0 else spec.loiter_clockwise
        pose = circle_step(pose, target, radius_m, clockwise=clockwise, spec=spec)
        if not pose.on_circle or item.command == CMD.NAV_LOITER_UNLIM:
            return pose, False
        if item.command == CMD.NAV_LOITER_TURNS:
            self._progress += abs(pose.turn_rate_rps) * spec.dt_s
            return pose, self._progress >= 2.0 * math.pi * float(item.param1)
        self._progress += spec.dt_s
        return pose, self._progress >= float(item.param1)
