"""The paper's simulator core: radio, kinematics, guidance, field and batched tours (numpy only).

Public surface (stable names others build on):

- Tours: :class:`ServiceMode`, :class:`TourPlan`, :func:`fly_tours` -> :class:`TourBatch`
  (``.lane(i)`` -> :class:`TourOutcome`, optional :class:`Trajectory` logs).
- Step level (the SITL): :func:`start_tours`, :func:`step_tours` -> :class:`TourState`;
  the field alone: :func:`field_lanes`, :func:`start_field`, :func:`step_field` with a
  :class:`Pose` (external-autopilot mode); :func:`compact` to drop rows of a state.
- Guidance primitives: :func:`loiter_approach_turn_rate_rps`, :func:`loiter_turn_rate_rps`,
  :func:`on_circle`, :func:`goto_turn_rate_rps`; kinematics: :func:`advance`, :func:`roll_rad`,
  :func:`dorsal_axis`, :func:`wrap_angle_rad`.
- Specs (``spec.py``): :class:`World`, :class:`RadioSpec`, :class:`AircraftSpec`,
  :class:`NodeTruth`, :class:`NoiseSource`.

Modules ``radio`` and ``sampling`` (erf, normal CDF/PPF, truncated normal) are public too.
"""

from sitl_sim.core import radio, sampling
from sitl_sim.core.batch import (
    DEFAULT_MAX_STEPS,
    TourBatch,
    TourOutcome,
    Trajectory,
    compact,
    fly_tours,
)
from sitl_sim.core.field import (
    UNIFORM_BLOCK,
    FieldLanes,
    FieldState,
    Pose,
    field_lanes,
    start_field,
    step_field,
)
from sitl_sim.core.guidance import (
    goto_turn_rate_rps,
    loiter_approach_turn_rate_rps,
    loiter_turn_rate_rps,
    on_circle,
)
from sitl_sim.core.kinematics import advance, dorsal_axis, roll_rad, wrap_angle_rad
from sitl_sim.core.spec import AircraftSpec, NodeTruth, NoiseSource, RadioSpec, World
from sitl_sim.core.tour import ServiceMode, TourLanes, TourPlan, TourState, start_tours, step_tours

__all__ = [
    "DEFAULT_MAX_STEPS",
    "UNIFORM_BLOCK",
    "AircraftSpec",
    "FieldLanes",
    "FieldState",
    "NodeTruth",
    "NoiseSource",
    "Pose",
    "RadioSpec",
    "ServiceMode",
    "TourBatch",
    "TourLanes",
    "TourOutcome",
    "TourPlan",
    "TourState",
    "Trajectory",
    "World",
    "advance",
    "compact",
    "dorsal_axis",
    "field_lanes",
    "fly_tours",
    "goto_turn_rate_rps",
    "loiter_approach_turn_rate_rps",
    "loiter_turn_rate_rps",
    "on_circle",
    "radio",
    "roll_rad",
    "sampling",
    "start_field",
    "start_tours",
    "step_field",
    "step_tours",
    "wrap_angle_rad",
]
