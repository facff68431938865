"""The shipped five-node mission rewritten with its nodes in another order (or some left out)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import yaml

from tests.daemon.conftest import ROOT

FIVE_NODE = ROOT / "missions" / "five_node"


def five_node_mission(out_dir: Path, order: Sequence[int], *, name: str = "mission.yaml") -> Path:
    """``missions/five_node/mission.yaml`` with ``nodes`` = the shipped nodes[i] for i in order."""
    data = yaml.safe_load((FIVE_NODE / "mission.yaml").read_text())
    data["nodes"] = [data["nodes"][i] for i in order]
    data["world"] = str(FIVE_NODE / "world.yaml")
    path = out_dir / name
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path
