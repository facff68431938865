"""Export formats: QGC WPL 110 loads with pymavlink's mavwp; .plan has the §5.3 shape."""

from __future__ import annotations

import json
from pathlib import Path

from ferry_gcs.daemon.export import plan_json, wpl_text  # sets MAVLINK20=1 before pymavlink

# A hand-made tour: home, a, one loiter (radius 2.5 m, clockwise), c; lat/lon degE7.
ITEMS = [
    {
        "seq": 0,
        "frame": 6,
        "command": 16,
        "x": -353632621,
        "y": 1491652374,
        "z": 0.0,
        "param1": 0.0,
        "param2": 0.0,
        "param3": 0.0,
        "param4": 0.0,
        "autocontinue": 1,
    },
    {
        "seq": 1,
        "frame": 6,
        "command": 16,
        "x": -353600000,
        "y": 1491600000,
        "z": 100.0,
        "param1": 0.0,
        "param2": 0.0,
        "param3": 0.0,
        "param4": 0.0,
        "autocontinue": 1,
    },
    {
        "seq": 2,
        "frame": 6,
        "command": 17,
        "x": -353650000,
        "y": 1491700000,
        "z": 100.0,
        "param1": 0.0,
        "param2": 0.0,
        "param3": 2.5,
        "param4": 0.0,
        "autocontinue": 1,
    },
    {
        "seq": 3,
        "frame": 6,
        "command": 16,
        "x": -353700000,
        "y": 1491750000,
        "z": 100.0,
        "param1": 0.0,
        "param2": 0.0,
        "param3": 0.0,
        "param4": 0.0,
        "autocontinue": 1,
    },
]


def test_wpl_loads_with_mavwp(tmp_path: Path) -> None:
    path = tmp_path / "tour.waypoints"
    path.write_text(wpl_text(ITEMS, home_alt_amsl_m=584.0))
    assert (
        path.read_text().splitlines()[1]
        == "0\t1\t0\t16\t0\t0\t0\t0\t-35.3632621\t149.1652374\t584.000000\t1"
    )
    # Imported here, after ferry_gcs: mavutil picks MAVLink 1 or 2 once, when it is first
    # imported, and mavwp builds MISSION_ITEM with the MAVLink 2 field count only under 2.
    from pymavlink import mavwp

    loader = mavwp.MAVWPLoader()
    assert loader.load(str(path)) == 4
    home, a, loiter, c = (loader.wp(i) for i in range(4))
    assert (home.frame, home.current, home.z) == (0, 1, 584.0)
    assert loiter.command == 17 and loiter.frame == 3 and loiter.param3 == 2.5
    # mavwp reads plain degrees; -35.365 deg is -353650000 degE7.
    assert round(loiter.x * 1e7) == -353650000 and round(loiter.y * 1e7) == 1491700000
    assert (a.z, c.command) == (100.0, 16)


def test_plan_shape() -> None:
    plan = json.loads(plan_json(ITEMS, home_alt_amsl_m=584.0, cruise_speed_mps=18.0))
    assert plan["fileType"] == "Plan" and plan["version"] == 1
    m = plan["mission"]
    assert (m["firmwareType"], m["vehicleType"], m["cruiseSpeed"]) == (3, 1, 18.0)
    assert m["plannedHomePosition"] == [-35.3632621, 149.1652374, 584.0]
    assert [it["command"] for it in m["items"]] == [16, 17, 16]  # home is not an item
    assert m["items"][1]["params"] == [0.0, 0.0, 2.5, 0.0, -35.365, 149.17, 100.0]
    assert [it["doJumpId"] for it in m["items"]] == [1, 2, 3]
