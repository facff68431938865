"""fly_tour's order of steps: hold (when the vehicle has one) before any of the tour is pushed."""

from __future__ import annotations

from typing import Any

import pytest

from daemon.lab_vehicle import LabVehicle
from ferry_gcs.config import MissionSpec
from ferry_gcs.config.problem import reference_proposal
from ferry_gcs.daemon.flight import fly_tour
from ferry_gcs.daemon.tour_setup import tour_setup
from ferry_gcs.errors import LinkError
from sitl_sim.core.spec import World


class _Recording(LabVehicle):
    """LabVehicle that also has a mode, and logs each call."""

    def __init__(self, *args: Any, hold_fails: bool = False, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.calls: list[str] = []
        self.hold_fails = hold_fails

    def hold(self) -> None:
        self.calls.append("hold")
        if self.hold_fails:
            raise LinkError("set mode 12: MAV_RESULT=4 FAILED")

    def push_node_params(self, component: int, values: Any) -> dict[str, float]:
        self.calls.append("node")
        return super().push_node_params(component, values)

    def push_radio_params(self, values: Any) -> dict[str, float]:
        self.calls.append("radio")
        return super().push_radio_params(values)

    def upload_mission(self, items: Any) -> Any:
        self.calls.append("upload")
        return super().upload_mission(items)

    def start_tour(self) -> str:
        self.calls.append("start")
        return super().start_tour()


def _setup(mission: MissionSpec) -> Any:
    return tour_setup(mission, reference_proposal(mission), tour_id=4, d_max_m=None)


def test_hold_comes_first_and_the_tour_is_flown(mission: MissionSpec, world: World) -> None:
    vehicle = _Recording(world, mission, seed=1)
    result = fly_tour(vehicle, _setup(mission), tour_timeout_s=5.0)
    assert vehicle.calls == ["hold", "node", "radio", "upload", "start"]
    assert result.report.tour_id == 4 and result.report.length_m > 40.0  # a -> node -> c


def test_a_refused_hold_aborts_the_attempt_before_any_push(
    mission: MissionSpec, world: World
) -> None:
    vehicle = _Recording(world, mission, seed=1, hold_fails=True)
    with pytest.raises(LinkError, match=r"^hold: set mode 12: MAV_RESULT=4 FAILED") as err:
        fly_tour(vehicle, _setup(mission), tour_timeout_s=5.0)
    assert err.value.step == "hold"  # the step is an attribute, not only text
    assert vehicle.calls == ["hold"]


def test_a_failed_step_names_itself_once(mission: MissionSpec, world: World) -> None:
    # A fault in the upload is the "mission upload" step; the ended flight records how it ended.
    vehicle = LabVehicle(world, mission, seed=1, faults={(4, 1): "upload"})
    with pytest.raises(
        LinkError, match=r"^mission upload: MISSION_ACK: MAV_MISSION_RESULT=1$"
    ) as err:
        fly_tour(vehicle, _setup(mission), tour_timeout_s=5.0)
    assert err.value.step == "mission upload"
    assert isinstance(err.value.__cause__, LinkError) and err.value.__cause__.step == "MISSION_ACK"
    result = fly_tour(vehicle, _setup(mission), tour_timeout_s=5.0)  # attempt 2 flies
    assert result.report.tour_id == 4 and result.ended_by == "item_reached"
