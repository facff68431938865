"""The lab: drives ``sitl_sim.core`` and ``ferry_gcs.learning`` in-process (no MAVLink)."""
