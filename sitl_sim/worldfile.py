"""World YAML <-> the simulator's truth (``sitl_sim.core.spec.World``) plus its WGS84 origin.

A world file is what only the simulator reads: true node positions and dipoles, noise sources,
radio constants and the aircraft model. Every problem is ONE ``SimInputError`` line
``FILE: dotted.path: problem``; the checks are the shared ``ferry_yaml`` ones, as for missions.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ferry_yaml.fields import (
    FieldError,
    check_keys,
    describe,
    read_yaml_mapping,
    swapped_hint,
    to_bool,
    to_int,
    to_number,
    to_string,
    to_vector,
    yaml_text,
)
from sitl_sim import SimInputError
from sitl_sim.core.spec import AircraftSpec, NodeTruth, NoiseSource, RadioSpec, World

__all__ = ["OLDER_WORLD_VALUES", "GeoOrigin", "LoadedWorld", "dump_world", "load_world",
           "world_from_dict", "world_to_dict", "yaml_text"]  # fmt: skip

# (lo, lo_open, hi) per field; every other float field must be > 0.
_RANGES: dict[str, tuple[float, bool, float | None]] = {
    "interference_duty": (0.0, False, 1.0),
    "altitude_m": (0.0, False, None),
    "max_turn_rate_dps": (0.0, True, 360.0),
}


OLDER_WORLD_VALUES: dict[str, dict[str, Any]] = {"radio": {"sigmoid_noise": False}}
"""For every spec field added after world files were first written: the value that does what
the simulator did before the field existed. A world file without the key (or without the
section) means what it meant when it was written, not today's default; ``world_to_dict``
writes every field, so files written now say what they mean."""


@dataclass(frozen=True, slots=True, kw_only=True)
class GeoOrigin:
    """WGS84 origin of the local ENU frame (the SITL needs it to report lat/lon)."""

    lat_deg: float
    lon_deg: float
    alt_m: float
    """Ground altitude of the origin above the WGS84 ellipsoid [m]."""


@dataclass(frozen=True, slots=True, kw_only=True)
class LoadedWorld:
    """A world file: the core ``World`` plus the origin it is placed at."""

    world: World
    origin: GeoOrigin
    version: int = 1


def load_world(path: str | Path) -> LoadedWorld:
    """Read and check a world file; dipoles come back as unit vectors."""
    path = Path(path)
    data = read_yaml_mapping_or_raise(path)
    try:
        return world_from_dict(data)
    except FieldError as exc:
        raise SimInputError(
            f"{path}: {exc.path}: {exc.problem}{swapped_hint(data, 'world')}"
        ) from None


def read_yaml_mapping_or_raise(path: Path) -> dict[str, Any]:
    """The file's top-level mapping; ``SimInputError`` naming the file otherwise."""
    try:
        return read_yaml_mapping(path)
    except FieldError as exc:
        raise SimInputError(f"{path}: {exc.path}: {exc.problem}") from None


def world_from_dict(data: Mapping[str, Any]) -> LoadedWorld:
    """Check a parsed world mapping. Raises ``FieldError`` (no file name) on a problem."""
    check_keys(data, "", required=("version", "name", "origin", "nodes", "start_m", "end_m"),
                optional=("radio", "aircraft", "noise_sources"))  # fmt: skip
    version = to_int(data["version"], "version")
    if version != 1:
        raise FieldError("version", f"unsupported version {version} (this ferry reads 1)")
    world = World(
        name=to_string(data["name"], "name"),
        radio=_section(RadioSpec, data.get("radio"), "radio"),
        aircraft=_section(AircraftSpec, data.get("aircraft"), "aircraft"),
        nodes=_nodes(data["nodes"]),
        noise_sources=_noise_sources(data.get("noise_sources")),
        start_m=_xy(data["start_m"], "start_m"),
        end_m=_xy(data["end_m"], "end_m"),
    )
    return LoadedWorld(world=world, origin=_origin(data["origin"]), version=version)


def world_to_dict(world: World, origin: GeoOrigin) -> dict[str, Any]:
    """The mapping ``world_from_dict`` reads back into an equal world."""
    return {
        "version": 1,
        "name": world.name,
        "origin": dataclasses.asdict(origin),
        "radio": dataclasses.asdict(world.radio),
        "aircraft": dataclasses.asdict(world.aircraft),
        "start_m": list(world.start_m),
        "end_m": list(world.end_m),
        "nodes": [
            {
                "id": n.id,
                "position_m": list(n.position_m),
                "dipole": list(n.dipole),
                "req_bits": n.req_bits,
            }
            for n in world.nodes
        ],
        "noise_sources": [
            {"position_m": list(s.position_m), "power_w": s.power_w} for s in world.noise_sources
        ],
    }


def dump_world(world: World, origin: GeoOrigin, path: str | Path, *, header: str = "") -> None:
    """Write a world file (``header`` lines become ``#`` comments); same input, same bytes."""
    Path(path).write_text(yaml_text(world_to_dict(world, origin), header=header), encoding="utf-8")


def _section(cls: type[Any], data: object, path: str) -> Any:
    """A RadioSpec/AircraftSpec from a mapping of its fields, each checked like its default;
    a field the mapping lacks takes `OLDER_WORLD_VALUES`, else the default."""
    older: dict[str, float | bool] = dict(OLDER_WORLD_VALUES.get(path, {}))
    if data is None:
        return cls(**older)
    fields = {f.name: f.default for f in dataclasses.fields(cls)}
    values: dict[str, float | bool] = older
    for key, value in check_keys(data, path, optional=tuple(fields)).items():
        where, default = f"{path}.{key}", fields[key]
        if isinstance(default, bool):
            values[key] = to_bool(value, where)
        else:
            lo, lo_open, hi = _RANGES.get(key, (0.0, True, None))
            values[key] = to_number(value, where, lo=lo, lo_open=lo_open, hi=hi)
    return cls(**values)


def _nodes(data: object) -> tuple[NodeTruth, ...]:
    if not isinstance(data, list):
        raise FieldError("nodes", f"expected a list of nodes, got {describe(data)}")
    if not data:
        raise FieldError("nodes", "empty: a world needs at least one node")
    nodes: list[NodeTruth] = []
    first_index: dict[str, int] = {}
    for i, item in enumerate(data):
        where = f"nodes[{i}]"
        check_keys(item, where, required=("id", "position_m", "dipole", "req_bits"))
        node_id = to_string(item["id"], f"{where}.id")
        if node_id in first_index:
            first = first_index[node_id]
            raise FieldError(f"{where}.id", f"duplicate id {node_id!r} (also nodes[{first}])")
        first_index[node_id] = i
        nodes.append(NodeTruth(
            id=node_id,
            position_m=_xy(item["position_m"], f"{where}.position_m"),
            dipole=_unit(item["dipole"], f"{where}.dipole"),
            req_bits=to_number(item["req_bits"], f"{where}.req_bits", lo=0.0, lo_open=True),
        ))  # fmt: skip
    return tuple(nodes)


def _noise_sources(data: object) -> tuple[NoiseSource, ...]:
    if data is None:
        return ()
    if not isinstance(data, list):
        raise FieldError("noise_sources", f"expected a list, got {describe(data)}")
    out = []
    for i, item in enumerate(data):
        where = f"noise_sources[{i}]"
        check_keys(item, where, required=("position_m", "power_w"))
        x, y, z = to_vector(item["position_m"], f"{where}.position_m", 3)
        power_w = to_number(item["power_w"], f"{where}.power_w", lo=0.0)
        out.append(NoiseSource(position_m=(x, y, z), power_w=power_w))
    return tuple(out)


def _unit(value: object, path: str) -> tuple[float, float, float]:
    """Normalise a dipole axis; one already unit to 1e-12 is kept bit for bit (dump -> load)."""
    x, y, z = to_vector(value, path, 3)
    norm = math.sqrt(x * x + y * y + z * z)
    if norm == 0.0:
        raise FieldError(path, "zero vector has no direction")
    if abs(norm - 1.0) <= 1e-12:
        return (x, y, z)
    return (x / norm, y / norm, z / norm)


def _origin(data: object) -> GeoOrigin:
    check_keys(data, "origin", required=("lat_deg", "lon_deg", "alt_m"))
    assert isinstance(data, dict)
    return GeoOrigin(
        lat_deg=to_number(data["lat_deg"], "origin.lat_deg", lo=-90.0, hi=90.0),
        lon_deg=to_number(data["lon_deg"], "origin.lon_deg", lo=-180.0, hi=180.0),
        alt_m=to_number(data["alt_m"], "origin.alt_m", lo=-500.0, hi=10000.0),
    )


def _xy(value: object, path: str) -> tuple[float, float]:
    x, y = to_vector(value, path, 2)
    return (x, y)
