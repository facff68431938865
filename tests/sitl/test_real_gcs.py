"""Real ground stations against ``ferry-sitl serve`` (slow; skipped unless installed).

MAVProxy is looked up as ``$FERRY_MAVPROXY`` or ``mavproxy.py`` on PATH (install it in a scratch
venv: ``pip install --no-deps MAVProxy pyserial``; never in the project venv). Commands are piped
into its prompt after delays, as docs/SITL.md describes; its console output is checked.
"""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

import pytest

from sitl_sim.worldfile import load_world
from tests.sitl.test_serve_tour import tour_items

pytestmark = [pytest.mark.slow, pytest.mark.integration]

MAVPROXY = os.environ.get("FERRY_MAVPROXY") or shutil.which("mavproxy.py")

SCRIPT = [
    (4.0, "set param_ftp False"),
    (1.0, "wp load {wpl}"),
    (4.0, "wp list"),
    (3.0, "set target_component 25"),
    (0.5, "param fetch"),
    (4.0, "param set P_TARGET 0.5"),
    (2.0, "param show P_TARGET"),
    (0.5, "param set P_TARGET 1.5"),
    (2.0, "param show P_TARGET"),
    (0.5, "set target_component 1"),
    (0.5, "mode AUTO"),
    (2.0, "arm throttle"),
    (20.0, "status MISSION_CURRENT"),
    (1.0, "set requireexit True"),
    (0.5, "exit"),
]


def write_wpl(items: list[dict], path: Path) -> None:
    """QGC WPL 110 of mission items: a header line, then per item INDEX CURRENT FRAME COMMAND
    P1..P4 LAT LON ALT AUTOCONTINUE, tab-separated (lat/lon in degrees from degE7; line 0 home)."""
    lines = ["QGC WPL 110"]
    for it in items:
        lines.append(
            "\t".join(
                str(v)
                for v in (
                    it["seq"],
                    1 if it["seq"] == 0 else 0,
                    0 if it["seq"] == 0 else it["frame"],
                    it["command"],
                    it["param1"],
                    it["param2"],
                    it["param3"],
                    it["param4"],
                    f"{it['x'] * 1e-7:.7f}",
                    f"{it['y'] * 1e-7:.7f}",
                    it["z"],
                    1,
                )
            )
        )
    path.write_text("\n".join(lines) + "\n")


@pytest.mark.skipif(MAVPROXY is None, reason="MAVProxy not installed (FERRY_MAVPROXY)")
def test_mavproxy_loads_lists_flies_and_sets_node_params(sitl, world_path, tmp_path) -> None:
    loaded = load_world(world_path)
    node = loaded.world.nodes[0]
    items = tour_items(loaded, (node.position_m[0] + 0.7, node.position_m[1] - 0.4))
    wpl = tmp_path / "tour.waypoints"
    write_wpl(items, wpl)
    port, proc = sitl("--speedup", "5", "--seed", "11")
    feed = "".join(f"sleep {delay}; echo '{cmd.format(wpl=wpl)}'; " for delay, cmd in SCRIPT)
    shell = subprocess.Popen(
        [
            "bash",
            "-c",
            f"{{ {feed} }} | {MAVPROXY} --master=udpout:127.0.0.1:{port} "
            f"--state-basedir={tmp_path}",
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        start_new_session=True,
    )
    try:
        out, _ = shell.communicate(timeout=90)
    finally:
        if shell.poll() is None:
            os.killpg(shell.pid, 9)
            shell.wait(5)
    (tmp_path / "mavproxy.out").write_text(out)
    assert "Got MISSION_ACK: TYPE_MISSION: ACCEPTED" in out
    # wp list read the loiter back, in the frame ArduPlane downloads it with: a relative-alt
    # item sent as GLOBAL_RELATIVE_ALT_INT (6) comes back as GLOBAL_RELATIVE_ALT (3), as
    # ArduPlane 4.6 answers (docs/SITL.md); MAVProxy prints "command frame lat lon alt".
    assert "\n17 3 40.1299727000 -105.2400404000 3.000000" in out, out
    assert "Saved 4 waypoints" in out
    assert "Received 4 parameters" in out  # node 25: P_TARGET RT_DB SIGMA PHI
    assert "P_TARGET         0.5" in out and "refused 1.5" in out
    assert "DO_SET_MODE: ACCEPTED" in out and "COMPONENT_ARM_DISARM: ACCEPTED" in out
    assert "mission_state : 5" in out  # the tour reached its last item
    assert "fence breach" not in out and proc.poll() is None
