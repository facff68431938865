"""What one tour pushes: geofence clamp, node params inside their ranges, radio params order."""

from __future__ import annotations

import dataclasses
import math

import pytest

from ferry_gcs.config import Geofence, MissionSpec
from ferry_gcs.daemon.tour_setup import REFERENCE_TOUR_ID, tour_setup
from ferry_gcs.learning.trial import PowerParams, Proposal
from ferry_gcs.mavlink.codec import items_to_tour


def _proposal(xy: tuple[float, float], *, rt_db: float = -30.0) -> Proposal:
    return Proposal(
        waypoints_m=(xy,), power=(PowerParams(p_target_frac=0.8, rt_db=rt_db, sigma_frac=0.2),)
    )


def test_waypoint_outside_the_fence_is_clamped_and_logged(mission: MissionSpec) -> None:
    fenced = dataclasses.replace(mission, geofence=Geofence(max_radius_m=5.0))
    setup = tour_setup(fenced, _proposal((6.0, 8.0)), tour_id=3, d_max_m=100.0)
    # |(6, 8)| = 10 m; the radius projection scales it by 5/10 onto the fence: (3, 4).
    assert setup.waypoints_m[0] == pytest.approx((3.0, 4.0), abs=1e-12)
    (clamp,) = setup.clamps
    assert clamp.visit == 0 and clamp.proposed_m == (6.0, 8.0)
    decoded = items_to_tour(setup.items, origin=mission.origin)
    # degE7 is ~1.1 cm of latitude: the uploaded loiter is the clamped point to within 2 cm.
    assert math.dist(decoded.waypoints_m[0], (3.0, 4.0)) < 0.02


def test_inside_the_fence_nothing_moves(mission: MissionSpec) -> None:
    fenced = dataclasses.replace(mission, geofence=Geofence(max_radius_m=50.0))
    setup = tour_setup(fenced, _proposal((1.5, -2.5)), tour_id=0, d_max_m=100.0)
    assert setup.waypoints_m == ((1.5, -2.5),) and setup.clamps == ()


def test_params_and_radio_order(mission: MissionSpec) -> None:
    setup = tour_setup(mission, _proposal((0.0, 0.0), rt_db=-math.inf), tour_id=41, d_max_m=119.0)
    # -inf (Reference, Half-power) is outside RT_DB's [-40, 40]: it goes out as -40.
    assert setup.node_params == {25: {"P_TARGET": 0.8, "RT_DB": -40.0, "SIGMA": 0.2, "PHI": 1.0}}
    assert list(setup.radio_params)[-1] == "TOUR_ID"
    assert setup.radio_params == {
        "D_MAX_M": 119.0,
        "D_HARDMAX_M": 0.0,
        "OPPORTUNISTIC": 1.0,
        "SERVE1": 0.0,
        "REQ1": 20.0,
        "TOUR_ID": 41.0,
    }
    assert [it.command for it in setup.items] == [16, 16, 17, 16]


def test_reference_tour_has_no_failsafe_and_no_service_draws(mission: MissionSpec) -> None:
    from ferry_gcs.config.problem import reference_proposal

    setup = tour_setup(
        mission, reference_proposal(mission), tour_id=REFERENCE_TOUR_ID, d_max_m=None
    )
    assert setup.radio_params["OPPORTUNISTIC"] == 0.0 and setup.radio_params["D_MAX_M"] == 0.0
    assert setup.node_params[25]["P_TARGET"] == 1.0 and setup.node_params[25]["SIGMA"] == 0.0
    assert setup.waypoints_m == (mission.nodes[0].assumed_position_m,)


def test_tour_id_range(mission: MissionSpec) -> None:
    with pytest.raises(ValueError, match="tour_id"):
        tour_setup(mission, _proposal((0.0, 0.0)), tour_id=2**24, d_max_m=1.0)
