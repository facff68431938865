"""The base policies: waypoint placement (eqs. 8-9) and node transmit power (eqs. 13-14)."""

from ferry_gcs.learning.policies import power, waypoint

__all__ = ["power", "waypoint"]
