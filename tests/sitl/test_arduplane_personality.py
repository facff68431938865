"""The SITL's ArduPlane personality reproduces ArduPlane 4.6.2's wire behaviours
(docs/SITL.md, "The ArduPlane personality").

Sans-I/O, fake clock: each test drives ``Vehicle`` with pymavlink-shaped messages and reads what
it answers. The GCS side's handling of each behaviour is tested in tests/protocol and
tests/daemon; here the point is that the SITL behaves so (a regression in the GCS is caught
without the real firmware).
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from sitl_sim.core.problems import generate_problem
from sitl_sim.vehicle.autopilot import RTL, Boot
from sitl_sim.vehicle.geo import Origin
from sitl_sim.vehicle.mission_items import CMD
from sitl_sim.vehicle.personality import PX4
from sitl_sim.vehicle.server import Vehicle
from sitl_sim.vehicle.telemetry import Streams

GCS = (255, 190)
ORIGIN = Origin(lat_deg=40.1306, lon_deg=-105.2444, alt_m=1700.0)
PREARM = 0x10000000


class Clock:
    def __init__(self) -> None:
        self.t_s = 100.0

    def __call__(self) -> float:
        return self.t_s


def m(kind: str, **fields: object) -> SimpleNamespace:
    ns = SimpleNamespace(target_system=1, target_component=1, mission_type=0, **fields)
    ns.get_type = lambda: kind
    ns.get_srcSystem = lambda: GCS[0]
    ns.get_srcComponent = lambda: GCS[1]
    return ns


def cmd(command: int, *p: float) -> SimpleNamespace:
    ps = [*p, 0, 0, 0, 0, 0, 0, 0][:7]
    return m(
        "COMMAND_LONG", command=command, **{f"param{i + 1}": float(v) for i, v in enumerate(ps)}
    )


def item(seq: int, command: int = CMD.NAV_WAYPOINT, **over: object) -> SimpleNamespace:
    lat, lon = ORIGIN.to_e7(-20.0 + 10.0 * seq, 5.0)
    fields = dict(
        seq=seq,
        frame=6,
        command=command,
        current=0,
        autocontinue=1,
        param1=0.0,
        param2=0.0,
        param3=0.0,
        param4=0.0,
        x=lat,
        y=lon,
        z=3.0,
    )
    fields.update(over)
    return m("MISSION_ITEM_INT", **fields)


def ack(out: list) -> int:
    return next(o.fields["result"] for o in out if o.name == "command_ack")


def vehicle(boot: Boot | None = None, clock: Clock | None = None, **kw: object) -> Vehicle:
    world = generate_problem("single-node", rng=np.random.default_rng(1)).world
    return Vehicle(world, ORIGIN, seed=0, clock=clock or Clock(), boot=boot, **kw)


def upload(v: Vehicle, items: list[SimpleNamespace]) -> list:
    """Every request the vehicle sent, then its MISSION_ACK (or its first answer's ACK)."""
    out = v.on_message(m("MISSION_COUNT", count=len(items)))
    asked = [o for o in out if o.name.startswith("mission_request")]
    for it in items:
        out = v.on_message(it)
        asked += [o for o in out if o.name.startswith("mission_request")]
    return asked + [o for o in out if o.name == "mission_ack"]


def download(v: Vehicle) -> list[dict]:
    count = next(
        o.fields["count"]
        for o in v.on_message(m("MISSION_REQUEST_LIST"))
        if o.name == "mission_count"
    )
    return [v.on_message(m("MISSION_REQUEST_INT", seq=s))[0].fields for s in range(count)]


def tour_items() -> list[SimpleNamespace]:
    return [
        item(0),
        item(1, param2=18.7),
        item(2, CMD.NAV_LOITER_UNLIM, param3=-2.864),
        item(3, param2=18.7),
    ]


def test_upload_asks_with_mission_request_and_read_back_is_as_arduplane_stores_it() -> None:
    v = vehicle()
    out = upload(v, tour_items())
    assert [o.name for o in out[:4]] == ["mission_request"] * 4  # legacy id 40, not _INT
    assert out[-1].name == "mission_ack" and out[-1].fields["type"] == 0
    held = download(v)
    home = held[0]
    assert (home["frame"], home["z"]) == (0, ORIGIN.alt_m)  # item 0 overwritten with home
    assert [h["frame"] for h in held[1:]] == [3, 3, 3]  # GLOBAL_RELATIVE_ALT for _INT (6)
    assert held[2]["param3"] == -2.0  # whole metres, sign (direction) kept
    assert held[1]["param2"] == held[3]["param2"] == 18.0  # NAV_WAYPOINT radius in a byte


def test_px4_personality_keeps_the_int_requests_frames_and_radii() -> None:
    v = vehicle(personality=PX4)
    px4_items = [
        item(0, param2=18.7),
        item(1, CMD.NAV_LOITER_UNLIM, param3=-2.864),
        item(2, param2=18.7),
    ]  # no home item: a at seq 0
    out = upload(v, px4_items)
    assert {o.name for o in out[:3]} == {"mission_request_int"}
    held = download(v)
    assert [h["frame"] for h in held] == [6, 6, 6] and held[1]["param3"] == -2.864


def test_prearm_delay_refuses_arm_and_shows_in_sys_status() -> None:
    clock = Clock()
    v = vehicle(Boot(prearm_delay_s=20.0), clock)
    streams = Streams(v.autopilot, components=[], t0_s=clock())

    def health() -> int:
        return streams.message(1)[0].fields["onboard_control_sensors_health"] & PREARM

    out = v.on_message(cmd(400, 1))
    assert ack(out) == 4 and not v.autopilot.armed  # MAV_RESULT_FAILED
    assert any(o.name == "statustext" and o.fields["text"].startswith(b"PreArm") for o in out)
    assert streams.message(1)[0].fields["onboard_control_sensors_present"] & PREARM
    assert health() == 0
    clock.t_s += 20.0
    assert health() == PREARM
    assert ack(v.on_message(cmd(400, 1))) == 0 and v.autopilot.armed


def test_mission_count_refused_with_no_space_just_after_boot() -> None:
    clock = Clock()
    v = vehicle(Boot(count_refused_s=1.0), clock)
    out = v.on_message(m("MISSION_COUNT", count=4))
    assert [(o.name, o.fields["type"]) for o in out if o.name.startswith("mission_")] == [
        ("mission_ack", 4)
    ]  # NO_SPACE
    clock.t_s += 1.0
    assert upload(v, tour_items())[-1].fields["type"] == 0


def test_message_interval_faster_than_the_loop_allows_is_denied() -> None:
    v = vehicle()
    out = v.on_message(cmd(511, 33, 20_000))  # 20 ms < 1.25 x 20 ms loop period
    assert ack(out) == 2 and 33 not in v.autopilot.intervals_us
    assert any(b"too fast" in o.fields["text"] for o in out if o.name == "statustext")
    assert ack(v.on_message(cmd(511, 33, 25_000))) == 0  # the fastest a 50 Hz loop accepts
    assert ack(vehicle(personality=PX4).on_message(cmd(511, 33, 20_000))) == 0


def test_on_the_ground_only_a_takeoff_gets_it_flying_then_rtl_at_the_mission_end() -> None:
    v = vehicle(Boot(on_ground=True), field_on=False)
    ap = v.autopilot
    assert ap.relative_alt_m == 0.0
    upload(v, tour_items())
    v.on_message(cmd(224, 1))
    v.on_message(cmd(176, 1, 10))
    assert ack(v.on_message(cmd(400, 1))) == 0
    x0 = ap.pose.x_m
    for _ in range(20):
        v.step()
    assert (ap.pose.x_m, ap.relative_alt_m, ap.current_seq) == (x0, 0.0, 1)  # held on the ground
    upload(v, [item(0), item(1, CMD.NAV_TAKEOFF, x=0, y=0, z=3.0, param1=15.0)])
    v.on_message(cmd(224, 1))
    out = v.on_message(cmd(176, 1, 10))
    out += v.step()
    reached = [o.fields["seq"] for o in out if o.name == "mission_item_reached"]
    assert reached == [1] and ap.airborne and ap.relative_alt_m == 3.0
    assert ap.mode == RTL and out[-1].name == "heartbeat" and out[-1].fields["custom_mode"] == 11


def _current(out: list) -> tuple[int, int, int, int]:
    f = [o for o in out if o.name == "mission_current"][-1].fields
    return f["seq"], f["total"], f["mission_state"], f["mission_mode"]


def test_a_tour_uploaded_after_the_takeoff_keeps_item_1_current_as_arduplane() -> None:
    # Measured on ArduPlane 4.6.2 (seq, total, mission_state, mission_mode): the takeoff
    # mission done (RTL) -> tour uploaded (1, 3, 5, 0) -> DO_SET_MISSION_CURRENT 1 (1, 3, 2, 0)
    # -> AUTO (1, 3, 3, 1): item 1 never stops being current, so a follower cannot wait for
    # "seq becomes 1" to see the new mission (the field's start, tests/sitl/test_companion.py).
    v = vehicle(Boot(on_ground=True), field_on=False)
    upload(v, [item(0), item(1, CMD.NAV_TAKEOFF, x=0, y=0, z=3.0, param1=15.0)])
    v.on_message(cmd(224, 1))
    v.on_message(cmd(176, 1, 10))
    v.on_message(cmd(400, 1))
    out = v.step()
    assert v.autopilot.mode == RTL and _current(out) == (1, 1, 5, 0)
    out = v.on_message(m("MISSION_COUNT", count=4))
    for it in tour_items():
        out = v.on_message(it)
    assert _current(out) == (1, 3, 5, 0)
    v.on_message(cmd(176, 1, 12))  # LOITER: still complete (the 1 Hz stream shows it)
    assert _current([v.autopilot.mission_current()]) == (1, 3, 5, 0)
    assert _current(v.on_message(cmd(224, 1))) == (1, 3, 2, 0)
    v.on_message(cmd(176, 1, 10))
    assert _current([v.autopilot.mission_current()]) == (1, 3, 3, 1)
    # PX4's face keeps the spec's "suspended" (2) outside its mission mode.
    assert _current([vehicle(personality=PX4).autopilot.mission_current()])[3] == 2
