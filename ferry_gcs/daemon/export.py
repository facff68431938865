"""Mission files for other ground stations: QGC WPL 110 and QGroundControl ``.plan``.

Input is the codec's MISSION_ITEM_INT records as dicts (seq 0 = home, lat/lon degE7, frame 6 =
GLOBAL_RELATIVE_ALT_INT). MAVLINK.md §5.2: WPL line 0 is home (CURRENT=1, frame 0 absolute),
the mission follows in frame 3 (GLOBAL_RELATIVE_ALT) with lat/lon in plain degrees. §5.3: a
``.plan`` carries home as ``plannedHomePosition`` and lists the items without it.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from typing import Any

__all__ = ["plan_json", "wpl_text"]

MAV_FRAME_GLOBAL = 0
MAV_FRAME_GLOBAL_RELATIVE_ALT = 3
MAV_AUTOPILOT_ARDUPILOTMEGA = 3
MAV_TYPE_FIXED_WING = 1


def _deg(e7: int) -> float:
    return int(e7) / 1e7


def wpl_text(items: Sequence[dict[str, Any]], *, home_alt_amsl_m: float) -> str:
    """A QGC WPL 110 file of a tour mission (``items[0]`` is home)."""
    home, rest = items[0], items[1:]
    lines = ["QGC WPL 110",
             _wpl_line(0, 1, MAV_FRAME_GLOBAL, home, alt_m=home_alt_amsl_m)]
    lines += [_wpl_line(i, 0, MAV_FRAME_GLOBAL_RELATIVE_ALT, it, alt_m=float(it["z"]))
              for i, it in enumerate(rest, start=1)]
    return "\n".join(lines) + "\n"


def _wpl_line(index: int, current: int, frame: int, it: dict[str, Any], *, alt_m: float) -> str:
    fields = [str(index), str(current), str(frame), str(int(it["command"])),
              *(f"{float(it[f'param{k}']):.8g}" for k in range(1, 5)),
              f"{_deg(it['x']):.7f}", f"{_deg(it['y']):.7f}", f"{alt_m:.6f}",
              str(int(it.get("autocontinue", 1)))]
    return "\t".join(fields)


def plan_json(items: Sequence[dict[str, Any]], *, home_alt_amsl_m: float,
              cruise_speed_mps: float) -> str:
    """A QGroundControl ``.plan`` (JSON) of a tour mission (``items[0]`` is home)."""
    home = items[0]
    simple = [
        {
            "type": "SimpleItem",
            "autoContinue": bool(int(it.get("autocontinue", 1))),
            "command": int(it["command"]),
            "frame": MAV_FRAME_GLOBAL_RELATIVE_ALT,
            "params": [float(it[f"param{k}"]) for k in range(1, 5)]
            + [_deg(it["x"]), _deg(it["y"]), float(it["z"])],
            "doJumpId": i,
            "Altitude": float(it["z"]),
            "AltitudeMode": 1,
            "AMSLAltAboveTerrain": None,
        }
        for i, it in enumerate(items[1:], start=1)
    ]
    plan = {
        "fileType": "Plan",
        "version": 1,
        "groundStation": "ferry-gcs",
        "mission": {
            "version": 2,
            "firmwareType": MAV_AUTOPILOT_ARDUPILOTMEGA,
            "vehicleType": MAV_TYPE_FIXED_WING,
            "cruiseSpeed": float(cruise_speed_mps),
            "hoverSpeed": 0.0,
            "plannedHomePosition": [_deg(home["x"]), _deg(home["y"]), float(home_alt_amsl_m)],
            "items": simple,
        },
        "geoFence": {"version": 2, "circles": [], "polygons": []},
        "rallyPoints": {"version": 2, "points": []},
    }
    return json.dumps(plan, indent=2) + "\n"
