"""``serve --autopilot px4``: PX4 HEARTBEAT and custom modes, mission from seq 0, seqs on the wire;
and an upload to a completed mission while armed in AUTO waits for an explicit start. Sans-I/O."""

from __future__ import annotations

from dataclasses import replace

import pytest

from sitl_sim.vehicle.personality import ARDUPLANE, PX4
from sitl_sim.vehicle.server import Vehicle
from tests.sitl.test_companion import (
    GCS,
    ORIGIN,
    Clock,
    command,
    five_node_world,
    msg,
    set_params,
    set_serve,
    tour_items,
    upload,
)

# PX4 custom_mode = main_mode << 16 | sub_mode << 24 (px4_custom_mode.h); AUTO main mode 4:
PX4_AUTO_MISSION = 4 * 2**16 + 4 * 2**24  # sub MISSION 4: 262144 + 67108864 = 67371008
PX4_AUTO_LOITER = 4 * 2**16 + 3 * 2**24  # sub LOITER 3: 262144 + 50331648 = 50593792
PX4_AUTO_RTL = 4 * 2**16 + 5 * 2**24  # sub RTL 5: 262144 + 83886080 = 84148224


def _ack(out: list) -> int:
    return next(o.fields["result"] for o in out if o.name == "command_ack")


def _px4_items(items: list[dict]) -> list[dict]:
    """The ArduPilot-layout tour without its home item, renumbered from 0 (what a PX4 GCS sends)."""
    return [{**it, "seq": k} for k, it in enumerate(items[1:])]


def _fly(v: Vehicle, start: list[tuple[int, ...]]) -> tuple[list[int], list[int], list]:
    """Send the start commands, step until the tour ends: (reached seqs, current seqs, outputs)."""
    outs: list = []
    for cmd in start:
        outs += command(v, *cmd)
    for _ in range(100_000):
        if not v.mission_active:
            break
        outs += v.step()
    reached = [o.fields["seq"] for o in outs if o.name == "mission_item_reached"]
    current = [o.fields["seq"] for o in outs if o.name == "mission_current"]
    return reached, current, outs


def _vehicle(personality, items: list[dict], order: list[int]) -> Vehicle:
    world = five_node_world()[0]
    v = Vehicle(world, ORIGIN, seed=4, field_on=True, clock=Clock(), personality=personality)
    set_params(v.radio, tour_id=7)
    set_serve(v.radio, order)
    upload(v, items)
    return v


def test_px4_heartbeat_and_modes_are_px4_encoded() -> None:
    world = five_node_world()[0]
    v = Vehicle(world, ORIGIN, seed=0, clock=Clock(), personality=PX4)
    hb = v.autopilot.heartbeat().fields
    assert (hb["autopilot"], hb["custom_mode"]) == (12, PX4_AUTO_LOITER)  # starts in LOITER
    assert _ack(command(v, 176, 1, 4, 5)) == 0  # DO_SET_MODE main 4 / sub 5 = AUTO.RTL
    assert v.autopilot.heartbeat().fields["custom_mode"] == PX4_AUTO_RTL
    assert _ack(command(v, 176, 1, 10)) == 2  # ArduPlane's AUTO number means nothing to PX4
    assert _ack(command(v, 176, 1, 4, 9)) == 2  # unknown AUTO sub mode
    v.on_message(msg("SET_MODE", GCS, target_system=1, base_mode=1, custom_mode=PX4_AUTO_MISSION))
    assert v.autopilot.heartbeat().fields["custom_mode"] == PX4_AUTO_MISSION
    ardu = Vehicle(world, ORIGIN, seed=0, clock=Clock())
    assert (
        ardu.autopilot.heartbeat().fields["autopilot"],
        ardu.autopilot.heartbeat().fields["custom_mode"],
    ) == (3, 12)


def test_px4_mission_is_stored_from_seq_0_without_home() -> None:
    world, wps, order = five_node_world()
    items = _px4_items(tour_items(world, wps))  # a, 5 loiters, c: 7 items
    v = _vehicle(PX4, items, order)
    count = v.on_message(
        msg("MISSION_REQUEST_LIST", GCS, target_system=1, target_component=1, mission_type=0)
    )
    assert [o.fields["count"] for o in count if o.name == "mission_count"] == [7]
    got = v.on_message(
        msg("MISSION_REQUEST_INT", GCS, target_system=1, target_component=1, seq=0, mission_type=0)
    )
    first = next(o.fields for o in got if o.name == "mission_item_int")
    # seq 0 is the tour start a as uploaded, not home.
    assert (first["seq"], first["command"], first["x"], first["y"]) == (
        0,
        16,
        items[0]["x"],
        items[0]["y"],
    )
    last = v.on_message(
        msg("MISSION_REQUEST_INT", GCS, target_system=1, target_component=1, seq=7, mission_type=0)
    )
    assert [o.fields["type"] for o in last if o.name == "mission_ack"] == [13]  # INVALID_SEQUENCE


def test_px4_tour_equals_the_ardupilot_tour_with_seqs_one_lower() -> None:
    world, wps, order = five_node_world()
    items = tour_items(world, wps)
    ardu = _vehicle(ARDUPLANE, items, order)
    px4 = _vehicle(PX4, _px4_items(items), order)
    # Each personality's own start: set current a, AUTO, arm.
    r_ardu, c_ardu, _ = _fly(ardu, [(224, 1), (176, 1, 10), (400, 1)])
    r_px4, c_px4, _ = _fly(px4, [(224, 0), (176, 1, 4, 4), (400, 1)])
    assert r_ardu == [1, 2, 3, 4, 5, 6, 7]  # a, five loiters, c
    assert r_px4 == [s - 1 for s in r_ardu]
    assert c_px4 == [max(s - 1, 0) for s in c_ardu]
    assert px4.last_tour is not None and ardu.last_tour is not None
    assert px4.last_tour.report(aborted=False) == ardu.last_tour.report(aborted=False)
    assert px4.autopilot.mission_current().fields["total"] == 7


def test_px4_mission_start_and_set_current_take_wire_seqs() -> None:
    world, wps, order = five_node_world()
    px4 = _vehicle(PX4, _px4_items(tour_items(world, wps)), order)
    reached, _, _ = _fly(px4, [(300, 0, 0)])  # MISSION_START first item 0 = a
    assert reached[0] == 0 and reached[-1] == 6
    out = command(px4, 224, 7)  # one past c
    assert _ack(out) == 2


STAYS_IN_AUTO = replace(ARDUPLANE, rtl_at_mission_end=False)
"""ArduPlane's wire face on an autopilot that stays in AUTO after the mission's end (ArduPlane
itself switches to RTL there: then the next tour is started from RTL, test_arduplane_boot)."""


def _finished(personality=STAYS_IN_AUTO) -> tuple[Vehicle, list[dict]]:
    world, wps, order = five_node_world()
    items = tour_items(world, wps)
    v = _vehicle(personality, items, order)
    _fly(v, [(224, 1), (176, 1, 10), (400, 1)])
    assert v.autopilot.mission_state == 5 and v.autopilot.armed and v.autopilot.mode == 10
    return v, items


def test_arduplane_switches_to_rtl_at_the_end_of_a_tour() -> None:
    world, wps, order = five_node_world()
    v = _vehicle(ARDUPLANE, tour_items(world, wps), order)
    _fly(v, [(224, 1), (176, 1, 10), (400, 1)])
    ap = v.autopilot
    assert (ap.mission_state, ap.armed, ap.mode) == (5, True, 11)  # RTL, circling home


def test_upload_while_armed_in_auto_after_a_tour_waits_for_the_start() -> None:
    v, items = _finished()
    moved = [replace_xy(it, 40) for it in items]
    upload(v, moved)
    ap = v.autopilot
    outs = [o for _ in range(400) for o in v.step()]  # 100 s of flight
    assert not ap.touring and ap.mission_state == 5
    assert [o for o in outs if o.name == "mission_item_reached"] == []
    # The explicit start: MISSION_START flies the new mission from a.
    reached, _, _ = _fly(v, [(300,)])
    assert reached == [1, 2, 3, 4, 5, 6, 7]


@pytest.mark.parametrize(
    "start",
    [[(224, 1)], [(176, 1, 12), (176, 1, 10)]],
    ids=["set-current-1-in-auto", "auto-entered"],
)
def test_after_a_held_upload_set_current_or_entering_auto_starts(start) -> None:
    v, items = _finished()
    upload(v, [replace_xy(it, 40) for it in items])
    for _ in range(8):
        v.step()
    reached, _, _ = _fly(v, start)
    assert v.last_tour is not None and reached == [1, 2, 3, 4, 5, 6, 7]


def replace_xy(item: dict, dx_e7: int) -> dict:
    """The same item a few degE7 east (a different mission, same layout)."""
    return {**item, "y": item["y"] + dx_e7} if item["seq"] > 0 else dict(item)


def test_personalities_translate_modes_both_ways() -> None:
    assert [PX4.custom_mode(m) for m in (0, 10, 11, 12)] == [
        1 * 2**16,
        PX4_AUTO_MISSION,
        PX4_AUTO_RTL,
        PX4_AUTO_LOITER,
    ]
    assert PX4.mode_of_custom(PX4_AUTO_LOITER) == 12 and PX4.mode_of_custom(10) == -1
    assert PX4.mode_of_command(4.0, 4.0) == 10 and PX4.mode_of_command(10.0, 0.0) == -1
    assert ARDUPLANE.custom_mode(12) == 12 and ARDUPLANE.mode_of_command(11.0, 3.0) == 11
    assert replace(PX4, home_item=True).seq_offset == 0 and PX4.seq_offset == 1
