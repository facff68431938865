"""Against the real bundled SITL: each tour's mission is verified before anything flies it.

Read from the run's traffic.tlog (both directions, in order): per tour the GCS sends LOITER
(DO_SET_MODE param2 = 12) before MISSION_COUNT, no MISSION_ITEM_REACHED comes in between the
upload and DO_SET_MODE AUTO (param2 = 10), and the tour's end and report are then received.
Before the LOITER hold the SITL flew each freshly uploaded mission flat out during the read-back.
"""

from __future__ import annotations

import itertools
from pathlib import Path

import pytest

from ferry_gcs.daemon.session import RunOptions, run_session
from ferry_gcs.mavlink.messages import (
    CommandLong,
    FerryTourSummary,
    MissionCount,
    MissionItemReached,
)
from ferry_gcs.mavlink.tlog import read_tlog
from tests.daemon.conftest import MISSION_PATH

pytestmark = pytest.mark.integration

MAV_CMD_DO_SET_MODE = 176


def _events(tlog: Path) -> list[str]:
    out = []
    types = (CommandLong, MissionCount, MissionItemReached, FerryTourSummary)
    for rec in read_tlog(tlog, types=types):
        m = rec.msg
        if rec.sent and isinstance(m, CommandLong) and m.command == MAV_CMD_DO_SET_MODE:
            out.append({12.0: "LOITER", 10.0: "AUTO"}[m.param2])
        elif rec.sent and isinstance(m, MissionCount):
            out.append("UPLOAD")
        elif not rec.sent and isinstance(m, MissionItemReached):
            out.append(f"REACHED{m.seq}")
        elif not rec.sent and isinstance(m, FerryTourSummary) and m.node_count:
            out.append(f"REPORT{m.tour_id}")
    return out


def test_every_tour_is_held_uploaded_verified_then_flown(tmp_path: Path) -> None:
    out = tmp_path / "run"
    run_session(RunOptions(mission_path=MISSION_PATH, out=out, algorithm="pgrl", trials=2, seed=5))
    events = _events(out / "traffic.tlog")
    starts = [i for i, e in enumerate(events) if e == "LOITER"] + [len(events)]
    assert len(starts) == 4  # Reference, trials 0 and 1
    for tour_id, (a, b) in zip((16777215, 0, 1), itertools.pairwise(starts), strict=True):
        tour = events[a:b]
        auto = tour.index("AUTO")
        # A late duplicate of the previous report may come in; no item is reached before AUTO.
        held = [e for e in tour[: auto + 1] if not e.startswith("REPORT")]
        assert held == ["LOITER", "UPLOAD", "AUTO"]
        flown = tour[auto + 1 :]
        assert flown[:3] == ["REACHED1", "REACHED2", "REACHED3"]  # a, the loiter, c
        assert f"REPORT{tour_id}" in flown
