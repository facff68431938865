"""The ground station's MAVLink edge: the only ferry_gcs package that imports pymavlink.

Layout (one module per MAVLink microservice, MAVSDK style):

- ``messages``: plain frozen dataclasses for every message the GCS sends or receives;
- ``convert``: pymavlink message objects <-> those dataclasses (the only place they meet);
- ``codec``: a tour <-> MISSION_ITEM_INT records (home at seq 0, or none for PX4; degE7);
- ``flavour``: ArduPilot vs PX4 (mission layout, custom-mode words, DO_SET_MODE params);
- ``mission_protocol``, ``params``, ``commands``, ``report``: sans-I/O state machines;
- ``link``: ``MavLink``, the socket, tlog, signing, heartbeat and the machine driver;
- ``vehicle``: ``VehicleClient``, what the daemon calls.

Wire contract: ``docs/PROTOCOL.md``.
"""

from __future__ import annotations

import os

# MAVLink 2 is needed for signing and the mission_type extension: select it before any pymavlink
# import anywhere in this package.
os.environ.setdefault("MAVLINK20", "1")

from ferry_gcs.mavlink.codec import MissionTour, items_to_tour, mismatches, tour_to_items
from ferry_gcs.mavlink.machine import Timeouts
from ferry_gcs.mavlink.messages import MissionItemInt, Target

__all__ = [
    "MavLink",
    "MissionItemInt",
    "MissionTour",
    "Target",
    "Timeouts",
    "VehicleClient",
    "items_to_tour",
    "mismatches",
    "read_signing_key",
    "tour_to_items",
]

_LAZY = {"MavLink": "link", "read_signing_key": "link", "VehicleClient": "vehicle"}


def __getattr__(name: str) -> object:
    # The socket side loads pymavlink; keep `import ferry_gcs.mavlink.codec` light.
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(f"ferry_gcs.mavlink.{_LAZY[name]}"), name)
    raise AttributeError(f"module 'ferry_gcs.mavlink' has no attribute {name!r}")
