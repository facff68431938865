"""The base policy the learner draws from: waypoint placement (eqs. 8-9).

The nodes' power policy (eqs. 13-14) is drawn on the vehicle side (``sitl_sim.core.field`` and
its compiled twin); the learner only pushes θ_p and reads the summed eligibility back. The
tests keep a scalar transcription of it (``tests/unit/ferry_gcs/learning/power_policy.py``) for
the finite-difference checks and the learner's toy world.
"""

from ferry_gcs.learning.policies import waypoint

__all__ = ["waypoint"]
