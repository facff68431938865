"""The mission loader: defaults, resolution, the generic learner check, round trip."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
import yaml

from ferry_gcs.config import (
    MissionSpec,
    TourOrder,
    dump_mission,
    load_mission,
    mission_to_dict,
)
from ferry_gcs.config.schema import nearest_neighbour_order
from ferry_gcs.errors import ConfigError
from ferry_yaml.fields import FieldError, to_number

HEAD = """version: 1
name: t
origin: {lat_deg: 40.13, lon_deg: -105.24, alt_m: 1690.0}
altitude_m: 3.0
start_m: [0.0, 0.0]
end_m: [40.0, 40.0]
"""
NODES = """nodes:
  - {id: a, assumed_position_m: [30.0, 0.0], req_bits: 10}
  - {id: b, assumed_position_m: [5.0, 5.0], req_bits: 20.0}
  - {id: c, assumed_position_m: [10.0, 10.0], req_bits: 30.0}
"""


def _write(tmp_path: Path, text: str, name: str = "mission.yaml") -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def test_defaults_and_resolution(tmp_path: Path) -> None:
    (tmp_path / "w.yaml").write_text("version: 1\n")
    spec = load_mission(_write(tmp_path, HEAD + NODES + "d_max_m: 120.0\nworld: w.yaml\n"))
    # r = v/ω = 1 / radians(20) = 180 / (20 π) = 2.8647889756541161 m
    assert spec.loiter_radius_m == pytest.approx(9.0 / math.pi, rel=1e-15)
    assert spec.loiter_clockwise is True and spec.acceptance_radius_m == 1.0
    assert spec.order is TourOrder.GIVEN and spec.tour_order == (0, 1, 2)
    assert spec.d_max_m == 120.0 and spec.reference_factor is None
    assert spec.world_path == (tmp_path / "w.yaml").resolve()
    assert spec.nodes[0].req_bits == 10.0 and isinstance(spec.nodes[0].req_bits, float)
    assert spec.node_weights == (1.0, 1.0, 1.0)
    assert spec.reward.rho == 3.0 == spec.learner.rho


def test_nearest_order_goes_greedy_from_the_start(tmp_path: Path) -> None:
    spec = load_mission(_write(tmp_path, HEAD + NODES + "order: nearest\nreference_factor: 2.0\n"))
    # From (0,0): b at 7.07, c at 14.1, a at 30 -> b; from b: c at 7.07 -> c; then a.
    assert spec.tour_order == (1, 2, 0)


def test_nearest_ties_go_to_the_lower_index() -> None:
    assert nearest_neighbour_order((0.0, 0.0), [(1.0, 0.0), (-1.0, 0.0)]) == (0, 1)


def test_learner_section_overrides_by_name(tmp_path: Path) -> None:
    text = (
        HEAD
        + NODES
        + "reference_factor: 2.0\n"
        + (
            "learner:\n  trials_per_epoch: 8\n  waypoint_step_m: 1\n  rt_bounds_db: [-30, 30]\n"
            "  autodetect_tau: 1000\n  meta_step_rule: plain\nreward:\n  rho: 2.0\n"
            "  node_weights: {b: 0.5}\n"
        )
    )
    spec = load_mission(_write(tmp_path, text))
    assert spec.learner.trials_per_epoch == 8
    assert spec.learner.waypoint_step_m == 1.0
    assert spec.learner.rt_bounds_db == (-30.0, 30.0)
    assert spec.learner.autodetect_tau == 1000.0
    assert spec.learner.meta_step_rule == "plain"
    assert spec.reward.rho == 2.0 == spec.learner.rho
    assert spec.node_weights == (1.0, 0.5, 1.0)


@pytest.mark.parametrize(
    ("extra", "where", "problem"),
    [
        ("learner: {waypoint_sigma_m: 0.0}\n", "learner.waypoint_sigma_m", "must be > 0"),
        ("learner: {meta_window: 0}\n", "learner.meta_window", "must be >= 1"),
        ("learner: {p_target_bounds: [0.0]}\n", "learner.p_target_bounds", "expected 2 numbers"),
        ("learner: {half_power_frac: '0.5'}\n", "learner.half_power_frac", "write 0.5"),
        (
            "learner: {meta_step_rule: newton}\n",
            "learner.meta_step_rule",
            "'newton' is not one of natural, plain",
        ),
        ("d_hardmax_m: 100.0\n", "d_hardmax_m", "below d_max_m 120"),
        ("geofence: {polygon_m: [[0, 0], [1, 1], [2, 2]]}\n", "geofence.polygon_m", "zero area"),
        ("seed: -3\n", "seed", "must be >= 0"),
        # HEAD is 6 lines, NODES 4, d_max_m 1: the repeated key sits on line 12.
        ("origin: {lat_deg: 91.0, lon_deg: 0.0, alt_m: 0.0}\n", "line 12", "duplicate key"),
    ],
)
def test_rejections(tmp_path: Path, extra: str, where: str, problem: str) -> None:
    path = _write(tmp_path, HEAD + NODES + "d_max_m: 120.0\n" + extra)
    with pytest.raises(ConfigError) as info:
        load_mission(path)
    message = str(info.value)
    assert message.startswith(f"{path}: {where}: ") and problem in message, message


def test_neither_range_limit_is_an_error(tmp_path: Path) -> None:
    path = _write(tmp_path, HEAD + NODES)
    with pytest.raises(ConfigError, match=r"d_max_m: missing: give d_max_m \[m\] or reference"):
        load_mission(path)


@pytest.mark.parametrize(
    ("text", "hint"),
    [
        ("1e6", "1.0e+6"),
        ("1.5E-3", "1.5e-3"),
        (".5e2", "0.5e+2"),
        ("-2e+4", "-2.0e+4"),
        ("7", "7.0"),
    ],
)
def test_numeric_strings_get_a_spelling_that_loads(text: str, hint: str) -> None:
    with pytest.raises(FieldError) as info:
        to_number(text, "x")
    assert info.value.problem.endswith(f"write {hint}")
    assert isinstance(yaml.safe_load(hint), float)  # the hint really is a float in YAML 1.1


def test_round_trip_through_yaml(tmp_path: Path) -> None:
    (tmp_path / "w.yaml").write_text("version: 1\n")
    text = (
        HEAD
        + NODES
        + (
            "order: nearest\nreference_factor: 2.0\nd_hardmax_m: 500.0\nworld: w.yaml\nseed: 7\n"
            "geofence: {polygon_m: [[-10, -10], [60, -10], [60, 60], [-10, 60]],"
            " max_radius_m: 80}\n"
            "reward: {node_weights: {c: 2.0}}\nlearner: {power_step: 0.1}\n"
        )
    )
    spec = load_mission(_write(tmp_path, text))
    out = tmp_path / "copy" / "resolved.yaml"
    out.parent.mkdir()
    dump_mission(spec, out, header="resolved copy\n\nof a test mission")
    again = load_mission(out)
    assert again == spec
    assert out.read_text().startswith("# resolved copy\n#\n# of a test mission\nversion: 1\n")
    assert mission_to_dict(again) == mission_to_dict(spec)
    assert isinstance(again, MissionSpec) and again.world_path == spec.world_path
