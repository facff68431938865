"""The one plausibility check of a tour report, and what the GCS watches of a flight for it.

Numbers: the single-node mission (a = (-20, 0), c = (20, 0), acceptance 1 m, 1 m/s aircraft);
an honest Reference tour of it flies ≈ 49 m in ≈ 49 s.
"""

from __future__ import annotations

import dataclasses
import math

import pytest

from ferry_gcs.daemon.flight_watch import FlightWatch
from ferry_gcs.daemon.plausibility import (
    FlightObservation,
    ImplausibleReport,
    ReportBounds,
    check_report,
    report_problems,
)
from ferry_gcs.learning.trial import NodeReport, TourReport
from ferry_gcs.mavlink.messages import (
    GlobalPositionInt,
    MissionCurrent,
    MissionItemReached,
)

BOUNDS = ReportBounds(n_nodes=2, straight_m=40.0, acceptance_m=1.0)
WATCHED = FlightObservation(min_s=48.5, max_s=49.5, max_speed_mps=1.0, fixes=196)


def _report(**kw: object) -> TourReport:
    node = NodeReport(energy_j=120.0, delivered_bits=20.0, req_bits=20.0, eligibility=(0.3, -0.1))
    base = TourReport(tour_id=3, length_m=49.0, duration_s=49.0, nodes=(node, node), failsafe=False)
    return dataclasses.replace(base, **kw)  # type: ignore[arg-type]


def _node(**kw: object) -> NodeReport:
    return dataclasses.replace(_report().nodes[0], **kw)  # type: ignore[arg-type]


def test_an_honest_report_passes() -> None:
    assert report_problems(_report(), BOUNDS, WATCHED) == []
    check_report(_report(), BOUNDS, WATCHED)


@pytest.mark.parametrize(
    ("lie", "reason"),
    [
        ({"length_m": math.nan}, "length_m nan is not a finite number"),
        ({"length_m": 1e30}, "farther than the aircraft can fly"),
        ({"length_m": -5.0}, "length_m -5.0 is negative"),
        ({"length_m": 30.0}, "shorter than the straight distance"),
        ({"duration_s": -1.0}, "duration_s -1.0 is not positive"),
        ({"duration_s": math.inf}, "duration_s inf is not a finite number"),
        ({"duration_s": 0.004}, "shorter than the flight the GCS watched"),
        ({"duration_s": 200.0}, "longer than the flight the GCS watched"),
        ({"nodes": (_node(energy_j=math.nan), _node())}, "node 0 energy_j nan"),
        ({"nodes": (_node(), _node(energy_j=math.inf))}, "node 1 energy_j inf"),
        ({"nodes": (_node(energy_j=-1.0), _node())}, "node 0 energy_j -1.0 is negative"),
        ({"nodes": (_node(eligibility=(math.nan, 0.0)), _node())}, "node 0 eligibility[0] nan"),
        ({"nodes": (_node(delivered_bits=-3.0), _node())}, "node 0 delivered_bits -3.0"),
        ({"nodes": (_node(),)}, "1 node records, the mission has 2 nodes"),
    ],
)
def test_each_lie_is_named(lie: dict[str, object], reason: str) -> None:
    with pytest.raises(ImplausibleReport, match="tour 3: implausible report: ") as info:
        check_report(_report(**lie), BOUNDS, WATCHED)
    assert reason in str(info.value)


def test_the_stated_tolerances_hold_at_their_edges() -> None:
    # Duration: 1 s + 5 % of the longest window (49.5 s): 3.475 s either way.
    tol_s = 1.0 + 0.05 * 49.5
    assert report_problems(_report(duration_s=48.5 - tol_s + 1e-6), BOUNDS, WATCHED) == []
    assert report_problems(_report(duration_s=48.5 - tol_s - 1e-3), BOUNDS, WATCHED)
    assert report_problems(_report(duration_s=49.5 + tol_s - 1e-6), BOUNDS, WATCHED) == []
    assert report_problems(_report(duration_s=49.5 + tol_s + 1e-3), BOUNDS, WATCHED)
    # Length: 1.1 × 1 m/s × (49.5 s + tol) + 1 m acceptance.
    reach_m = 1.1 * (49.5 + tol_s) + 1.0
    assert report_problems(_report(length_m=reach_m - 1e-6), BOUNDS, WATCHED) == []
    assert report_problems(_report(length_m=reach_m + 1e-3), BOUNDS, WATCHED)
    # The floor: |c - a| less the acceptance radius less 1 cm.
    assert report_problems(_report(length_m=39.0 - 0.01 + 1e-6), BOUNDS, WATCHED) == []
    assert report_problems(_report(length_m=39.0 - 0.011), BOUNDS, WATCHED)


def test_without_a_watch_only_the_values_and_the_floor_are_checked() -> None:
    assert report_problems(_report(length_m=1e6, duration_s=1e6), BOUNDS, None) == []
    assert report_problems(_report(length_m=math.nan), BOUNDS, None)
    assert report_problems(_report(length_m=10.0), BOUNDS, None)


# -- the watch -------------------------------------------------------------------------------


class _Link:
    def __init__(self) -> None:
        self.listeners: list = []

    def add_listener(self, fn: object) -> None:
        self.listeners.append(fn)

    def feed(self, msg: object) -> None:
        for fn in self.listeners:
            fn(msg)


class _Client:
    """The two ``Vehicle`` methods the watch uses: the autopilot's messages, and a drain."""

    def __init__(self, *, attached: bool = True) -> None:
        self.link = _Link()
        self.attached = attached

    def on_autopilot(self, callback: object) -> bool:
        if self.attached:
            self.link.add_listener(callback)
        return self.attached

    def drain(self) -> None:
        return None


def _fix(t_ms: int, x_m: float, vx_cms: int = 0, vy_cms: int = 100) -> GlobalPositionInt:
    # East along the equator: 1e-7 deg of longitude is 1.112 cm.
    lon = round(x_m / (6_371_000.0 * math.pi / 180.0) * 1e7)
    return GlobalPositionInt(
        time_boot_ms=t_ms,
        lat=0,
        lon=lon,
        alt=0,
        relative_alt=0,
        vx=vx_cms,
        vy=vy_cms,
        vz=0,
        hdg=9000,
        src_system=1,
        src_component=1,
    )


def _event(msg_cls: type, **kw: int) -> object:
    return msg_cls(src_system=1, src_component=1, **kw)


def _fly(
    feed: object,
    *,
    seqs: tuple[int, ...] = (1, 2, 3),
    t0_ms: int = 10_000,
    step_ms: int = 250,
    steps: int = 196,
) -> None:
    # ITEM_REACHED(a) at the first step, then the loiter (seq 2), then c at the end; a fix
    # follows each step's events (as the SITL sends them).
    feed(_event(MissionItemReached, seq=seqs[0]))
    feed(_fix(t0_ms, 0.0))
    for k in range(1, steps + 1):
        if k == 2:
            feed(_event(MissionCurrent, seq=seqs[1], total=3, mission_state=3))
        if k == steps:
            feed(_event(MissionItemReached, seq=seqs[2]))
            feed(_event(MissionCurrent, seq=seqs[2], total=3, mission_state=5))
        feed(_fix(t0_ms + k * step_ms, k * step_ms / 1000.0))


def test_the_watch_brackets_the_flight_by_the_autopilot_clock() -> None:
    client = _Client()
    watch = FlightWatch(client)  # type: ignore[arg-type]
    assert watch.attached
    client.link.feed(_fix(9_750, 0.0))  # before the start command
    watch.start(1, 3)
    client.link.feed(_event(MissionCurrent, seq=3, total=3, mission_state=5))  # stale
    assert not watch.flown
    _fly(client.link.feed)
    assert watch.flown
    obs = watch.observation()
    assert obs is not None
    # a reached between the fixes at 9.75 s and 10.0 s; c between 58.75 s and 59.0 s.
    assert obs.min_s == pytest.approx(58.75 - 10.0)
    assert obs.max_s == pytest.approx(59.0 - 9.75)
    # Chords of 0.25 m between degE7-rounded fixes (1.1 cm): up to 4.5 % fast, never slow.
    assert 1.0 <= obs.max_speed_mps <= 1.045
    check_report(_report(length_m=49.0, duration_s=49.0), BOUNDS, obs)
    with pytest.raises(ImplausibleReport, match="farther than the aircraft can fly"):
        check_report(_report(length_m=120.0, duration_s=49.0), BOUNDS, obs)


def test_a_report_of_a_tour_not_seen_flown_is_not_flown() -> None:
    client = _Client()
    watch = FlightWatch(client)  # type: ignore[arg-type]
    watch.start(1, 3)
    client.link.feed(_event(MissionItemReached, seq=1))
    client.link.feed(_fix(10_000, 0.0))
    assert not watch.flown  # started, c never reached
    obs = watch.observation()
    assert obs is not None and obs.max_s is None


def test_the_speed_comes_from_the_fixes_when_their_velocity_is_zero() -> None:
    client = _Client()
    watch = FlightWatch(client)  # type: ignore[arg-type]
    watch.start(1, 3)
    client.link.feed(_event(MissionItemReached, seq=1))
    for k in range(5):
        client.link.feed(_fix(1000 * k, 2.0 * k, vx_cms=0, vy_cms=0))
    obs = watch.observation()
    assert obs is not None and obs.max_speed_mps == pytest.approx(2.0, rel=1e-2)


def test_a_vehicle_without_a_link_is_not_watched() -> None:
    watch = FlightWatch(_Client(attached=False))  # type: ignore[arg-type]
    assert not watch.attached and watch.flown and watch.observation() is None
