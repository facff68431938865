"""The ferry MAVLink dialect: common.xml plus tour-report and node-identity messages (ferry.xml).

Both sides of the wire use it: ``sitl_sim.vehicle`` (the ferry radio) and ``ferry_gcs.mavlink``
(the ground station). It is the one thing they share, and it is MAVLink, not code of either side.

``install()`` registers the generated module as ``pymavlink.dialects.v20.ferry`` so that
``mavutil.mavlink_connection(..., dialect="ferry")`` speaks it.
"""

from __future__ import annotations

import os
import sys

os.environ.setdefault("MAVLINK20", "1")

DIALECT = "ferry"

__all__ = ["DIALECT", "install"]


def install() -> str:
    """Make ``dialect="ferry"`` loadable by pymavlink's mavutil; return the dialect name."""
    from ferry_dialect.v20 import ferry as module

    sys.modules.setdefault("pymavlink.dialects.v20.ferry", module)
    import pymavlink.dialects.v20 as v20

    if not hasattr(v20, "ferry"):
        v20.ferry = module
    return DIALECT
