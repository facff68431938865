"""Mission YAML -> checked ``MissionSpec`` (and back, for the run folder's resolved copy).

Every problem is reported as ONE ``ConfigError`` line ``FILE: dotted.path: problem``.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ferry_gcs.config.schema import (
    DEFAULT_LOITER_RADIUS_M,
    Geofence,
    MissionNode,
    MissionSpec,
    Origin,
    RewardSpec,
    TourOrder,
)
from ferry_gcs.errors import ConfigError
from ferry_gcs.learning.config import LearnerConfig
from ferry_yaml.fields import (
    FieldError,
    check_keys,
    read_yaml_mapping,
    swapped_hint,
    to_bool,
    to_int,
    to_number,
    to_string,
    to_vector,
    yaml_text,
)

__all__ = [
    "check_nodes_in_world",
    "dump_mission",
    "load_mission",
    "mission_from_dict",
    "mission_to_dict",
]

_REQUIRED = ("version", "name", "origin", "altitude_m", "start_m", "end_m", "nodes")
_OPTIONAL = (
    "order", "d_max_m", "reference_factor", "d_hardmax_m", "loiter_radius_m", "loiter_clockwise",
    "acceptance_radius_m", "reward", "geofence", "world", "learner", "seed",
)  # fmt: skip
_LEARNER_FIELDS = {f.name: f for f in dataclasses.fields(LearnerConfig)}


def load_mission(path: str | Path) -> MissionSpec:
    """Read and check a mission file; ``world:`` is resolved relative to the file."""
    path = Path(path)
    try:
        data = read_yaml_mapping(path)
    except FieldError as exc:
        raise ConfigError(f"{path}: {exc.path}: {exc.problem}") from None
    try:
        return mission_from_dict(data, base_dir=path.parent)
    except FieldError as exc:
        raise ConfigError(
            f"{path}: {exc.path}: {exc.problem}{swapped_hint(data, 'mission')}"
        ) from None


def mission_from_dict(data: Mapping[str, Any], *, base_dir: Path) -> MissionSpec:
    """Check a parsed mission mapping; raises ``FieldError`` (no file name) on a problem."""
    check_keys(data, "", required=_REQUIRED, optional=_OPTIONAL)
    version = to_int(data["version"], "version")
    if version != 1:
        raise FieldError("version", f"unsupported version {version} (this ferry reads 1)")
    nodes = _nodes(data["nodes"])
    d_max_m, factor = _range_limit(data)
    learner, reward = _learner_and_reward(data, [n.id for n in nodes])
    spec = MissionSpec(
        version=version,
        name=to_string(data["name"], "name"),
        origin=_origin(data["origin"], "origin"),
        altitude_m=to_number(data["altitude_m"], "altitude_m", lo=0.0, lo_open=True),
        start_m=_xy(data["start_m"], "start_m"),
        end_m=_xy(data["end_m"], "end_m"),
        nodes=nodes,
        order=_order(data.get("order", "given")),
        d_max_m=d_max_m,
        reference_factor=factor,
        d_hardmax_m=_optional_positive(data, "d_hardmax_m"),
        loiter_radius_m=_positive(
            data.get("loiter_radius_m", DEFAULT_LOITER_RADIUS_M), "loiter_radius_m"
        ),
        loiter_clockwise=to_bool(data.get("loiter_clockwise", True), "loiter_clockwise"),
        acceptance_radius_m=_positive(data.get("acceptance_radius_m", 1.0), "acceptance_radius_m"),
        reward=reward,
        geofence=_geofence(data["geofence"]) if "geofence" in data else None,
        world_path=_world_path(data["world"], base_dir) if "world" in data else None,
        learner=learner,
        seed=to_int(data["seed"], "seed", lo=0) if "seed" in data else None,
    )
    _check_consistency(spec)
    return spec


def check_nodes_in_world(
    spec: MissionSpec, world_node_ids: Sequence[str], *, mission_file: str | Path
) -> None:
    """Raise ``ConfigError`` on the first mission node whose id the world does not have, or
    on the first world node the mission does not list (the radio serves every node of its
    field, so ``ferry-gcs run`` refuses such a mission too)."""
    known = set(world_node_ids)
    for i, node in enumerate(spec.nodes):
        if node.id not in known:
            raise ConfigError(
                f"{mission_file}: nodes[{i}].id: {node.id!r} is not a node of the world "
                f"(world nodes: {', '.join(world_node_ids) or 'none'})"
            )
    listed = set(spec.node_ids)
    for node_id in world_node_ids:
        if node_id not in listed:
            raise ConfigError(
                f"{mission_file}: nodes: the world's node {node_id!r} is not in "
                "the mission; list every node of the world"
            )


def mission_to_dict(spec: MissionSpec) -> dict[str, Any]:
    """The mapping ``mission_from_dict`` reads back into an equal spec (paths absolute)."""
    out: dict[str, Any] = {
        "version": spec.version,
        "name": spec.name,
        "origin": dataclasses.asdict(spec.origin),
        "altitude_m": spec.altitude_m,
        "start_m": list(spec.start_m),
        "end_m": list(spec.end_m),
        "nodes": [
            {"id": n.id, "assumed_position_m": list(n.assumed_position_m), "req_bits": n.req_bits}
            for n in spec.nodes
        ],
        "order": str(spec.order),
    }
    if spec.d_max_m is not None:
        out["d_max_m"] = spec.d_max_m
    if spec.reference_factor is not None:
        out["reference_factor"] = spec.reference_factor
    if spec.d_hardmax_m is not None:
        out["d_hardmax_m"] = spec.d_hardmax_m
    out["loiter_radius_m"] = spec.loiter_radius_m
    out["loiter_clockwise"] = spec.loiter_clockwise
    out["acceptance_radius_m"] = spec.acceptance_radius_m
    out["reward"] = {"rho": spec.reward.rho}
    if spec.reward.node_weights:
        weights = zip(spec.node_ids, spec.reward.node_weights, strict=True)
        out["reward"]["node_weights"] = dict(weights)
    if spec.geofence is not None:
        out["geofence"] = _geofence_to_dict(spec.geofence)
    if spec.world_path is not None:
        out["world"] = str(spec.world_path)
    learner = dataclasses.asdict(spec.learner)
    out["learner"] = {k: list(v) if isinstance(v, tuple) else v for k, v in learner.items()}
    if spec.seed is not None:
        out["seed"] = spec.seed
    return out


def dump_mission(spec: MissionSpec, path: str | Path, *, header: str = "") -> None:
    """Write ``mission_to_dict(spec)`` as YAML (``header`` lines become ``#`` comments)."""
    Path(path).write_text(yaml_text(mission_to_dict(spec), header=header), encoding="utf-8")


def _nodes(data: object) -> tuple[MissionNode, ...]:
    if not isinstance(data, list):
        raise FieldError("nodes", f"expected a list of nodes, got {type(data).__name__}")
    if not data:
        raise FieldError("nodes", "empty: a tour needs at least one node")
    nodes: list[MissionNode] = []
    first_index: dict[str, int] = {}
    for i, raw in enumerate(data):
        where = f"nodes[{i}]"
        item = check_keys(raw, where, required=("id", "assumed_position_m", "req_bits"))
        node_id = to_string(item["id"], f"{where}.id")
        if node_id in first_index:
            first = first_index[node_id]
            raise FieldError(f"{where}.id", f"duplicate id {node_id!r} (also nodes[{first}])")
        first_index[node_id] = i
        nodes.append(
            MissionNode(
                id=node_id,
                assumed_position_m=_xy(item["assumed_position_m"], f"{where}.assumed_position_m"),
                req_bits=to_number(item["req_bits"], f"{where}.req_bits", lo=0.0, lo_open=True),
            )
        )
    return tuple(nodes)


def _range_limit(data: Mapping[str, Any]) -> tuple[float | None, float | None]:
    has_dmax, has_factor = "d_max_m" in data, "reference_factor" in data
    if has_dmax and has_factor:
        raise FieldError("d_max_m", "give exactly one of d_max_m and reference_factor, not both")
    if not (has_dmax or has_factor):
        raise FieldError("d_max_m", "missing: give d_max_m [m] or reference_factor (e.g. 2.0)")
    if has_dmax:
        return _positive(data["d_max_m"], "d_max_m"), None
    return None, to_number(data["reference_factor"], "reference_factor", lo=1.0)


def _learner_and_reward(
    data: Mapping[str, Any], ids: list[str]
) -> tuple[LearnerConfig, RewardSpec]:
    """The learner section (checked against LearnerConfig) and the reward; one ρ for both."""
    raw_learner = check_keys(
        _none_as_empty(data.get("learner")), "learner", optional=tuple(_LEARNER_FIELDS)
    )
    values = {
        k: _like_default(v, f"learner.{k}", _LEARNER_FIELDS[k]) for k, v in raw_learner.items()
    }
    raw_reward = check_keys(
        _none_as_empty(data.get("reward")), "reward", optional=("rho", "node_weights")
    )
    rho = values.get("rho", _LEARNER_FIELDS["rho"].default)
    if "rho" in raw_reward:
        rho_reward = to_number(raw_reward["rho"], "reward.rho", lo=1.0)
        if "rho" in values and values["rho"] != rho_reward:
            raise FieldError("reward.rho", f"{rho_reward:g} conflicts with learner.rho {rho:g}")
        rho = rho_reward
    weights = _node_weights(raw_reward.get("node_weights"), ids)
    return LearnerConfig(**{**values, "rho": rho}), RewardSpec(rho=rho, node_weights=weights)


def _like_default(value: object, path: str, spec: dataclasses.Field[Any]) -> Any:
    """Check a learner value against the type of its default; counts >= 1, sigmas/steps > 0."""
    default = spec.default
    positive = any(word in spec.name for word in ("sigma", "step"))
    if default is None:
        return None if value is None else to_number(value, path, lo=0.0, lo_open=True)
    if isinstance(default, bool):
        return to_bool(value, path)
    if isinstance(default, str) and "choices" in spec.metadata:
        text = to_string(value, path)
        if text not in spec.metadata["choices"]:
            raise FieldError(path, f"{text!r} is not one of {', '.join(spec.metadata['choices'])}")
        return text
    if isinstance(default, int):
        return to_int(value, path, lo=1)
    if isinstance(default, float):
        return to_number(value, path, lo=0.0 if positive else None, lo_open=positive)
    if isinstance(default, tuple):
        vec = to_vector(value, path, len(default))
        if len(vec) == 2 and vec[0] > vec[1]:
            raise FieldError(path, f"lower bound {vec[0]:g} above upper bound {vec[1]:g}")
        return vec
    raise FieldError(path, "cannot be set from a mission file")


def _node_weights(data: object, ids: list[str]) -> tuple[float, ...]:
    if data is None:
        return ()
    check_keys(data, "reward.node_weights", optional=ids)
    assert isinstance(data, dict)
    return tuple(to_number(data.get(i, 1.0), f"reward.node_weights.{i}", lo=0.0) for i in ids)


def _none_as_empty(value: object) -> object:
    """An empty section (``learner:`` with nothing under it) means all defaults."""
    return {} if value is None else value


def _origin(data: object, path: str) -> Origin:
    check_keys(data, path, required=("lat_deg", "lon_deg", "alt_m"))
    assert isinstance(data, dict)
    return Origin(
        lat_deg=to_number(data["lat_deg"], f"{path}.lat_deg", lo=-90.0, hi=90.0),
        lon_deg=to_number(data["lon_deg"], f"{path}.lon_deg", lo=-180.0, hi=180.0),
        alt_m=to_number(data["alt_m"], f"{path}.alt_m", lo=-500.0, hi=10000.0),
    )


def _geofence(data: object) -> Geofence:
    check_keys(data, "geofence", optional=("polygon_m", "max_radius_m"))
    assert isinstance(data, dict)
    if not data:
        raise FieldError("geofence", "empty: give polygon_m and/or max_radius_m")
    polygon: tuple[tuple[float, float], ...] = ()
    if "polygon_m" in data:
        raw = data["polygon_m"]
        if not isinstance(raw, list) or len(raw) < 3:
            raise FieldError("geofence.polygon_m", "expected a list of at least 3 [x, y] points")
        polygon = tuple(_xy(p, f"geofence.polygon_m[{i}]") for i, p in enumerate(raw))
        xs, ys = np.asarray(polygon).T
        if abs(float(np.dot(xs, np.roll(ys, -1)) - np.dot(ys, np.roll(xs, -1)))) < 1e-9:
            raise FieldError("geofence.polygon_m", "polygon has zero area")
    radius = None
    if "max_radius_m" in data:
        radius = _positive(data["max_radius_m"], "geofence.max_radius_m")
    return Geofence(polygon_m=polygon, max_radius_m=radius)


def _geofence_to_dict(fence: Geofence) -> dict[str, Any]:
    out: dict[str, Any] = {}
    if fence.polygon_m:
        out["polygon_m"] = [list(p) for p in fence.polygon_m]
    if fence.max_radius_m is not None:
        out["max_radius_m"] = fence.max_radius_m
    return out


def _check_consistency(spec: MissionSpec) -> None:
    hard_m, soft_m = spec.d_hardmax_m, spec.d_max_m
    if hard_m is not None and soft_m is not None and hard_m < soft_m:
        raise FieldError("d_hardmax_m", f"{hard_m:g} is below d_max_m {soft_m:g}")
    if spec.geofence is not None:
        for key in ("start_m", "end_m"):
            if not bool(spec.geofence.contains(np.asarray(getattr(spec, key)))):
                raise FieldError(key, f"{list(getattr(spec, key))} lies outside the geofence")


def _world_path(value: object, base_dir: Path) -> Path:
    path = (base_dir / to_string(value, "world")).resolve()
    if not path.is_file():
        raise FieldError("world", f"no such file: {path}")
    return path


def _order(value: object) -> TourOrder:
    text = to_string(value, "order")
    try:
        return TourOrder(text)
    except ValueError:
        raise FieldError("order", f"{text!r} is not one of: given, nearest") from None


def _xy(value: object, path: str) -> tuple[float, float]:
    x, y = to_vector(value, path, 2)
    return (x, y)


def _positive(value: object, path: str) -> float:
    return to_number(value, path, lo=0.0, lo_open=True)


def _optional_positive(data: Mapping[str, Any], key: str) -> float | None:
    return None if data.get(key) is None else _positive(data[key], key)
