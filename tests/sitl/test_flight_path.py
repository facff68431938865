"""``--no-field`` flight (navigator, item by item) follows the core tour's path; step caps;
set-current refusals explained. Sans-I/O."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sitl_sim.core.tour import start_tours, step_tours
from sitl_sim.vehicle.companion import FieldCompanion
from sitl_sim.vehicle.server import Vehicle
from sitl_sim.vehicle.tourflight import tour_inputs
from tests.sitl.test_companion import (
    ORIGIN,
    Clock,
    command,
    exchange,
    five_node_world,
    msg,
    set_serve,
    tour_items,
    upload,
)


def test_no_field_loiters_fly_the_core_path() -> None:
    world, wps, order = five_node_world()
    items = tour_items(world, wps)
    v = Vehicle(world, ORIGIN, seed=0, field_on=False, clock=Clock())
    upload(v, items)
    # The core's tour of the same mission, as serve builds it (loiter k serves node order[k]).
    radio = Vehicle(world, ORIGIN, seed=0, clock=Clock()).radio
    set_serve(radio, order)
    w, plan = tour_inputs(world, ORIGIN, v.autopilot.mission.items, radio)
    rngs = [np.random.default_rng([0, 0])]
    state = start_tours([w], [plan], rngs)
    command(v, 176, 1, 10)
    command(v, 400, 1)
    ap = v.autopilot
    assert (ap.pose.x_m, ap.pose.y_m) == pytest.approx(tuple(state.position_m[0]), abs=1e-9)
    worst_m, steps = 0.0, 0
    while not bool(state.done[0]):
        leg = int(state.leg[0])
        state = step_tours(state, rngs=rngs)
        v.step()
        steps += 1
        worst_m = max(
            worst_m,
            float(
                np.hypot(ap.pose.x_m - state.position_m[0, 0], ap.pose.y_m - state.position_m[0, 1])
            ),
        )
        turn = math.remainder(ap.pose.heading_rad - float(state.heading_rad[0]), 2 * math.pi)
        assert abs(turn) < 1e-9
        if int(state.leg[0]) != leg:  # the core released this loiter: release ours the same way
            ap.release_loiter()
    # The executor reached c at the same step (MISSION_CURRENT = last item, mission complete).
    assert ap.mission_state == 5 and ap.current_seq == len(items) - 1
    assert steps == int(state.steps[0]) > 500 and int(state.leg[0]) == 5
    assert worst_m < 1e-6  # the degE7 waypoints are decoded identically on both sides


def test_step_cap_aborts_serve_tour_and_no_field_loiter() -> None:
    world, wps, _order = five_node_world()
    items = tour_items(world, wps)
    v = Vehicle(world, ORIGIN, seed=0, field_on=True, clock=Clock())
    v.autopilot.max_steps = 30
    upload(v, items)
    command(v, 176, 1, 10)
    command(v, 400, 1)
    outs = []
    for _ in range(40):
        outs += v.step()
    texts = [o.fields["text"] for o in outs if o.name == "statustext"]
    assert texts == [b"flight aborted: step cap 30 reached"]
    summary = next(o for o in outs if o.name == "ferry_tour_summary")
    assert summary.fields["flags"] & 2 and summary.fields["duration_s"] == 30 * 0.25
    assert not v.mission_active and v.autopilot.mission_state == 5

    nf = Vehicle(world, ORIGIN, seed=0, field_on=False, clock=Clock())
    nf.autopilot.max_steps = 30
    upload(nf, items)
    command(nf, 300)  # MISSION_START: a loiter nobody releases
    for _ in range(31):
        nf.step()
    assert not nf.mission_active


def test_field_tour_step_cap_reports_aborted() -> None:
    world, wps, _ = five_node_world()
    items = tour_items(world, wps)
    clock = Clock()
    v = Vehicle(world, ORIGIN, seed=0, field_on=False, clock=clock)
    comp = FieldCompanion(world, ORIGIN, seed=4, clock=clock, max_steps=20)
    for out in comp.connect().autopilot:
        exchange(v, comp, v.on_message(msg(out, (1, 191))))
    upload(v, items)
    exchange(v, comp, command(v, 176, 1, 10))
    exchange(v, comp, command(v, 400, 1))
    for _ in range(25):
        exchange(v, comp, v.lock_step())
    report = comp.last_report
    assert report is not None and report.flags & 2 and report.duration_s == 20 * 0.25


def test_set_current_refused_with_ack_and_statustext() -> None:
    world, wps, _ = five_node_world()
    v = Vehicle(world, ORIGIN, seed=0, field_on=False, clock=Clock())
    upload(v, tour_items(world, wps))
    out = command(v, 224, 99)
    ack = next(o for o in out if o.name == "command_ack")
    assert ack.fields["result"] == 2 and ack.fields["target_system"] == 255
    assert [o.fields["text"] for o in out if o.name == "statustext"] == [
        b"set current 99: out of range"
    ]
    legacy = v.on_message(
        msg("MISSION_SET_CURRENT", (255, 190), target_system=1, target_component=1, seq=0)
    )
    assert [o.name for o in legacy] == ["statustext", "mission_current"]
