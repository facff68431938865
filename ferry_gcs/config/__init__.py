"""Mission files: frozen specs (``schema``), the YAML loader (``load``), its checks (the shared
``ferry_yaml``)."""

from ferry_gcs.config.load import (
    check_nodes_in_world,
    dump_mission,
    load_mission,
    mission_from_dict,
    mission_to_dict,
)
from ferry_gcs.config.schema import (
    Geofence,
    MissionNode,
    MissionSpec,
    Origin,
    RewardSpec,
    TourOrder,
)

__all__ = [
    "Geofence",
    "MissionNode",
    "MissionSpec",
    "Origin",
    "RewardSpec",
    "TourOrder",
    "check_nodes_in_world",
    "dump_mission",
    "load_mission",
    "mission_from_dict",
    "mission_to_dict",
]
