"""The field companion against the ``--no-field`` autopilot, sans-I/O and in lock-step.

The two ``Vehicle``/``FieldCompanion`` objects exchange their ``Outgoing`` records directly (each
turned into a message-shaped namespace), so a five-node tour is flown in well under a second and
compared with the same tour flown by ``serve``'s field (the core step API). No sockets.
"""

from __future__ import annotations

import logging
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from sitl_sim.core.problems import generate_problem
from sitl_sim.vehicle.autopilot import Boot
from sitl_sim.vehicle.companion import FieldCompanion, Release
from sitl_sim.vehicle.fieldtour import PoseSample, interpolate
from sitl_sim.vehicle.geo import Origin
from sitl_sim.vehicle.server import Vehicle
from sitl_sim.worldfile import load_world

ROOT = Path(__file__).resolve().parents[2]

ORIGIN = Origin(lat_deg=-35.3632621, lon_deg=149.1652374, alt_m=584.0)
GCS = (255, 190)
NODE_PARAMS = {"P_TARGET": 0.7, "RT_DB": -8.0, "SIGMA": 0.15, "PHI": 0.8}


class Clock:
    def __init__(self) -> None:
        self.t_s = 100.0

    def __call__(self) -> float:
        return self.t_s


def msg(out_or_name, src: tuple[int, int], **fields: object) -> SimpleNamespace:
    """A pymavlink-shaped message from an ``Outgoing`` (or a name and fields)."""
    if isinstance(out_or_name, str):
        name = out_or_name
    else:
        name, fields, src = out_or_name.name, out_or_name.fields, (1, out_or_name.component)
    ns = SimpleNamespace(**fields)
    ns.get_type = lambda: name.upper()
    ns.get_srcSystem = lambda: src[0]
    ns.get_srcComponent = lambda: src[1]
    return ns


def command(v: Vehicle, cmd: int, *p: float) -> list:
    ps = [*p, 0, 0, 0, 0, 0, 0, 0][:7]
    return v.on_message(
        msg(
            "COMMAND_LONG",
            GCS,
            target_system=1,
            target_component=1,
            command=cmd,
            **{f"param{i + 1}": float(x) for i, x in enumerate(ps)},
        )
    )


def upload(v: Vehicle, items: list[dict]) -> list:
    """Upload ``items``; returns what the autopilot sent after the last item (ACK, CURRENT)."""
    out = v.on_message(
        msg(
            "MISSION_COUNT",
            GCS,
            target_system=1,
            target_component=1,
            count=len(items),
            mission_type=0,
        )
    )
    for _ in range(len(items)):
        # ArduPlane asks with the legacy MISSION_REQUEST, PX4 with MISSION_REQUEST_INT.
        req = next(o for o in out if o.name in ("mission_request", "mission_request_int"))
        out = v.on_message(msg("MISSION_ITEM_INT", GCS, **items[req.fields["seq"]]))
    assert next(o for o in out if o.name == "mission_ack").fields["type"] == 0
    return out


def set_params(radio, tour_id: int) -> None:
    for j, node in enumerate(radio.nodes):
        for name, value in NODE_PARAMS.items():
            node.on_message(
                msg(
                    "PARAM_SET",
                    GCS,
                    target_system=1,
                    target_component=25 + j,
                    param_id=name.encode(),
                    param_value=value,
                    param_type=9,
                )
            )
    radio.params.on_message(
        msg(
            "PARAM_SET",
            GCS,
            target_system=1,
            target_component=191,
            param_id=b"TOUR_ID",
            param_value=float(tour_id),
            param_type=9,
        )
    )


def set_serve(radio, order: list[int]) -> None:
    """SERVEk = the node of the k-th loiter."""
    for k, j in enumerate(order):
        radio.params.on_message(
            msg(
                "PARAM_SET",
                GCS,
                target_system=1,
                target_component=191,
                param_id=f"SERVE{k + 1}".encode(),
                param_value=float(j),
                param_type=9,
            )
        )


def tour_items(world, waypoints_m) -> list[dict]:
    def item(seq: int, cmd: int, xy, p3: float = 0.0) -> dict:
        lat, lon = ORIGIN.to_e7(*xy)
        return dict(
            target_system=1,
            target_component=1,
            seq=seq,
            frame=6,
            command=cmd,
            current=0,
            autocontinue=1,
            param1=0.0,
            param2=0.0,
            param3=p3,
            param4=0.0,
            x=lat,
            y=lon,
            z=3.0,
            mission_type=0,
        )

    r_m = world.aircraft.turn_radius_m
    return (
        [item(0, 16, (0.0, 0.0)), item(1, 16, world.start_m)]
        + [item(2 + k, 17, wp, r_m) for k, wp in enumerate(waypoints_m)]
        + [item(2 + len(waypoints_m), 16, world.end_m)]
    )


def five_node_world():
    problem = generate_problem("five-node", rng=np.random.default_rng(21))
    order = np.argsort([np.hypot(*p) for p in problem.assumed_positions_m])
    wps = [problem.assumed_positions_m[j] for j in order]
    return problem.world, wps, [int(j) for j in order]


def serve_report(world, items, order, tour_id: int):
    v = Vehicle(world, ORIGIN, seed=4, field_on=True, clock=Clock())
    set_params(v.radio, tour_id)
    set_serve(v.radio, order)
    upload(v, items)
    command(v, 176, 1, 10)
    command(v, 400, 1)
    for _ in range(100_000):
        if not v.mission_active:
            break
        v.step()
    return v.last_tour.report(aborted=False)


def exchange(v: Vehicle, comp: FieldCompanion, outs: list) -> None:
    """Deliver the autopilot's outputs to the companion and its answers back, until quiet."""
    for _ in range(50):
        back = []
        for out in outs:
            back += comp.on_autopilot(msg(out, (1, 1))).autopilot
        if not back:
            return
        outs = []
        for out in back:
            outs += v.on_message(msg(out, (1, 191)))
    raise AssertionError("the exchange did not settle")


def split_report(
    world, items, order, tour_id: int, clock: Clock | None = None, boot: Boot | None = None
):
    clock = clock or Clock()
    v = Vehicle(world, ORIGIN, seed=0, field_on=False, clock=clock, boot=boot)
    comp = FieldCompanion(world, ORIGIN, seed=4, clock=clock)
    set_params(comp.radio, tour_id)
    set_serve(comp.radio, order)
    for out in comp.connect().autopilot:
        exchange(v, comp, v.on_message(msg(out, (1, 191))))
    assert v.field_peer
    upload(v, items)
    exchange(v, comp, command(v, 176, 1, 10))
    exchange(v, comp, command(v, 400, 1))
    steps = 0
    while v.mission_active and steps < 100_000:
        exchange(v, comp, v.lock_step())
        assert not v.waiting_for_field  # every step acknowledged before the next
        steps += 1
    return comp, v


def test_five_node_lock_step_equals_serve_field() -> None:
    world, wps, order = five_node_world()
    items = tour_items(world, wps)
    ref = serve_report(world, items, order, tour_id=3)
    comp, v = split_report(world, items, order, tour_id=3)
    got = comp.last_report
    assert got is not None and comp.radio.pending() == [3]
    # Same steps: the loiters are released at the same steps, the path is the core's path.
    assert got.duration_s == ref.duration_s
    # The field's length is the flown path (grid poses through degE7 rounding, chords on the
    # circles), the core's is v·t: measured +1.5e-4 at paper scale (1 cm in 0.25 m steps).
    assert got.length_m == pytest.approx(ref.length_m, rel=1e-3)
    assert got.length_m != ref.length_m
    assert got.flags == ref.flags == 4
    for g, r in zip(got.nodes, ref.nodes, strict=True):
        assert g.delivered_bits == r.delivered_bits == r.req_bits
        # degE7 (about 1 cm) and mm rounding of the pose the field sees; measured < 1e-3.
        assert g.energy_j == pytest.approx(r.energy_j, rel=2e-3)
        assert g.eligibility_p_target == pytest.approx(r.eligibility_p_target, rel=5e-3, abs=0.05)
    assert v.autopilot.current_seq == len(items) - 1
    # The same tour again (MISSION_START): the companion re-downloads and flies it identically.
    exchange(v, comp, command(v, 300))
    for _ in range(100_000):
        if not v.mission_active:
            break
        exchange(v, comp, v.lock_step())
    assert comp.last_report == got and comp.last_report is not got


def test_release_refused_sends_statustext_and_no_ack_gives_up() -> None:
    clock = Clock()
    rel = Release(clock=clock, retry_s=0.5, tries=3)
    cmd = rel.start(4).autopilot[0]
    assert (cmd.name, cmd.fields["command"], cmd.fields["param1"]) == ("command_long", 224, 4.0)
    refused = rel.on_ack(SimpleNamespace(command=224, result=2))
    assert b"refused (result 2)" in refused.gcs[0].fields["text"] and rel.failures == 1
    rel.start(5)
    clock.t_s += 0.6
    assert rel.poll().autopilot[0].fields["confirmation"] == 1  # re-sent
    clock.t_s += 0.6
    assert rel.poll().autopilot[0].fields["confirmation"] == 2
    clock.t_s += 0.6
    gave_up = rel.poll()
    assert gave_up.autopilot == [] and b"no COMMAND_ACK" in gave_up.gcs[0].fields["text"]
    rel.start(6)
    rel.seen_current(6)  # the ACK was lost but the item is current: settled, no re-send
    clock.t_s += 1.0
    assert rel.poll().autopilot == [] and rel.failures == 2


def test_interpolate_golden() -> None:
    a = PoseSample(time_s=1.0, x_m=0.0, y_m=0.0, z_m=3.0, heading_rad=3.0, roll_rad=0.2)
    b = PoseSample(time_s=1.5, x_m=1.0, y_m=-2.0, z_m=3.0, heading_rad=-3.0, roll_rad=0.0)
    mid = interpolate(a, b, 1.25)
    # Halfway: (0.5, -1.0); heading 3.0 -> -3.0 the short way turns +(2π − 6) rad, half of it.
    assert (mid.x_m, mid.y_m, mid.roll_rad) == (0.5, -1.0, 0.1)
    assert mid.heading_rad == pytest.approx(3.0 + (2 * np.pi - 6.0) / 2, rel=1e-12)
    assert interpolate(a, b, 2.0) is b and interpolate(a, b, 0.0).x_m == 0.0


def test_failed_download_gives_up_the_tour_and_acks_every_step() -> None:
    world, _, _ = five_node_world()
    clock = Clock()
    comp = FieldCompanion(world, ORIGIN, seed=4, clock=clock)
    ap = (1, 1)

    def gpi(t_ms: int):
        lat, lon = ORIGIN.to_e7(*world.start_m)
        return msg(
            "GLOBAL_POSITION_INT", ap, time_boot_ms=t_ms, lat=lat, lon=lon, relative_alt=3000
        )

    def current(seq: int):
        return msg("MISSION_CURRENT", ap, seq=seq, total=7, mission_state=3, mission_mode=1)

    comp.on_autopilot(msg("NAMED_VALUE_INT", ap, time_boot_ms=0, name=b"FIELD_LOCK", value=1))
    comp.on_autopilot(current(1))
    assert comp.on_autopilot(gpi(0)).autopilot[0].fields["value"] == 0  # not touring: acked
    comp.on_autopilot(current(2))  # left a; the download (never answered) is still running
    assert comp.on_autopilot(gpi(250)).autopilot == []  # held until the mission is known
    clock.t_s += 6.0
    assert comp.poll().gcs and not comp.download.busy and comp.download.failed == 1
    # (serve --no-field answers each of our 1 Hz HEARTBEATs with FIELD_LOCK)
    comp.on_autopilot(msg("NAMED_VALUE_INT", ap, time_boot_ms=250, name=b"FIELD_LOCK", value=1))
    sends = comp.on_autopilot(gpi(500))
    assert [o.fields["value"] for o in sends.autopilot] == [250, 500]
    assert sends.gcs[0].fields["text"] == b"field: mission download failed; no field tour"
    assert comp.tour is None


def test_no_step_acks_to_an_autopilot_that_did_not_ask_for_them() -> None:
    # A real ArduPilot forwards NAMED_VALUE_INT to every port: the field sends FIELD_STEP only
    # to `serve --no-field`, which asks with FIELD_LOCK, and stops 3 s after the last ask.
    world, _, _ = five_node_world()
    clock = Clock()
    comp = FieldCompanion(world, ORIGIN, seed=4, clock=clock)
    ap = (1, 1)
    lat, lon = ORIGIN.to_e7(*world.start_m)

    def gpi(t_ms: int):
        return msg(
            "GLOBAL_POSITION_INT", ap, time_boot_ms=t_ms, lat=lat, lon=lon, relative_alt=3000
        )

    assert [comp.on_autopilot(gpi(t)).autopilot for t in (0, 100, 200)] == [[], [], []]
    comp.on_autopilot(msg("NAMED_VALUE_INT", ap, time_boot_ms=250, name=b"FIELD_LOCK", value=1))
    acks = comp.on_autopilot(gpi(300)).autopilot
    assert [(o.name, o.fields["name"], o.fields["value"]) for o in acks] == [
        ("named_value_int", b"FIELD_STEP", 300)
    ]
    clock.t_s += 3.5
    assert comp.on_autopilot(gpi(400)).autopilot == [] and comp.step_acks == 1


def test_setting_a_tour_id_again_drops_its_stale_report() -> None:
    # A GCS killed mid-tour and resumed re-flies the tour under the same TOUR_ID: the report
    # the field kept (and kept re-sending) from the killed flight must not be taken for it.
    world, wps, order = five_node_world()
    comp, _ = split_report(world, tour_items(world, wps), order, tour_id=7)
    radio = comp.radio
    assert radio.pending() == [7]
    ask = msg("FERRY_TOUR_REPORT_REQUEST", GCS, target_system=1, target_component=191, tour_id=7)
    assert radio.on_message(ask)[0].fields["node_count"] == 5  # the kept report, served
    set_params(radio, 7)
    assert radio.pending() == [] and radio.poll() == []  # neither re-sent ...
    summary = radio.on_message(ask)[0].fields
    assert (summary["tour_id"], summary["node_count"]) == (7, 0)  # ... nor served: not ready


def test_a_tour_after_a_takeoff_mission_is_followed_although_item_1_stays_current() -> None:
    # ArduPlane 4.6.2 from the ground: the GCS flies a takeoff-only mission (home, NAV_TAKEOFF),
    # ArduPlane completes it at item 1 and switches to RTL, then the tour is uploaded and
    # MISSION_CURRENT stays at seq 1 (total 1 -> 3). The field once kept the start it had seen on
    # the takeoff mission and, at "left a", began with the takeoff mission it had downloaded
    # then: "not a ferry tour mission", no tour, the loiter never released.
    world, wps, order = five_node_world()
    clock = Clock()
    v = Vehicle(world, ORIGIN, seed=0, field_on=False, clock=clock, boot=Boot(on_ground=True))
    comp = FieldCompanion(world, ORIGIN, seed=4, clock=clock)
    set_params(comp.radio, 5)
    set_serve(comp.radio, order)
    for out in comp.connect().autopilot:
        exchange(v, comp, v.on_message(msg(out, (1, 191))))
    takeoff = tour_items(world, wps)[:2]
    takeoff[1] = {**takeoff[1], "command": 22, "x": 0, "y": 0, "param1": 15.0}
    exchange(v, comp, upload(v, takeoff))
    exchange(v, comp, command(v, 224, 1))
    exchange(v, comp, command(v, 176, 1, 10))
    exchange(v, comp, command(v, 400, 1))
    exchange(v, comp, v.lock_step())  # the takeoff: done, RTL
    ap = v.autopilot
    assert ap.airborne and ap.mode == 11 and (ap.current_seq, ap.mission_state) == (1, 5)
    items = tour_items(world, wps)
    exchange(v, comp, upload(v, items))
    assert (ap.current_seq, ap.mission_state) == (1, 5)  # as ArduPlane: item 1 still current
    exchange(v, comp, command(v, 224, 1))
    exchange(v, comp, command(v, 176, 1, 10))
    steps = 0
    while v.mission_active and steps < 100_000:
        exchange(v, comp, v.lock_step())
        steps += 1
    report = comp.last_report
    assert report is not None and report.tour_id == 5 and report.flags == 4  # complete
    assert all(n.delivered_bits == n.req_bits for n in report.nodes)
    ref = serve_report(world, items, order, tour_id=5)
    assert report.duration_s == ref.duration_s  # the same tour as from the air


def test_loiters_flown_on_arduplanes_wider_circle_are_latched_and_released(caplog) -> None:
    # ArduPlane 4.6.2 flies a commanded 51 m NAV_LOITER_UNLIM on 75.7 m (× 1.47): the field
    # must latch on the circle really flown (loiter current, circling the centre) and release
    # the loiter once its node's data are in. Field scale: from a, 360 m out, the SITL joins
    # the wide circle from outside, so the commanded radius is never crossed.
    world = load_world(ROOT / "missions" / "field_scale" / "world.yaml").world
    node = world.nodes[0].position_m
    items = tour_items(world, [(float(node[0]), float(node[1]))])
    exact, _ = split_report(world, items, [0], tour_id=3)
    caplog.set_level(logging.INFO, logger="sitl_sim.vehicle.fieldtour")
    wide, _ = split_report(world, items, [0], tour_id=3, boot=Boot(loiter_widen=1.47))
    got = wide.last_report
    assert got is not None and got.flags == 4  # completed, the node's data delivered
    assert got.nodes[0].delivered_bits == got.nodes[0].req_bits
    r_m = world.aircraft.turn_radius_m
    latched = [
        float(rec.getMessage().split(" at ")[1].split(" m ")[0])
        for rec in caplog.records
        if "on the circle" in rec.getMessage()
    ]
    assert len(latched) == 1 and 1.4 * r_m < latched[0] < 1.55 * r_m  # on the wide circle
    # Farther from the node, the same data take longer than on the paper's circle.
    assert got.duration_s > exact.last_report.duration_s
