"""The MAVLink face of the simulator: autopilot (1), ferry radio (191), nodes (25 + j).

Every component is sans-I/O (messages in, ``Outgoing`` records out, injected clock); only
``link`` touches pymavlink's connection and ``server.run`` is the loop.
"""

__all__ = ["autopilot", "link", "mission_server", "params", "radio", "server", "tourflight"]
