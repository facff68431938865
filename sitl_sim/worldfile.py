"""World YAML <-> the simulator's truth (``sitl_sim.core.spec.World``) plus its WGS84 origin.

A world file is what only the simulator reads: true node positions and dipoles, noise sources,
radio constants and the aircraft model. Every problem is ONE ``SimInputError`` line
``FILE: dotted.path: problem``. The small checking helpers below are a twin of
``ferry_gcs.config.check`` (the two packages may not import each other); keep them alike.
"""

from __future__ import annotations

import dataclasses
import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from sitl_sim import SimInputError
from sitl_sim.core.spec import AircraftSpec, NodeTruth, NoiseSource, RadioSpec, World

__all__ = ["GeoOrigin", "LoadedWorld", "dump_world", "load_world", "world_from_dict",
           "world_to_dict", "yaml_text"]  # fmt: skip

# (lo, lo_open, hi) per field; every other float field must be > 0.
_RANGES: dict[str, tuple[float, bool, float | None]] = {
    "interference_duty": (0.0, False, 1.0),
    "altitude_m": (0.0, False, None),
    "max_turn_rate_dps": (0.0, True, 360.0),
}
_NUMERIC_LOOKING = re.compile(r"^\s*[-+]?(\d[\d_]*\.?\d*|\.\d+)([eE][-+]?\d+)?\s*$")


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
    try:
        return world_from_dict(_read_yaml_mapping(path))
    except _FieldError as exc:
        raise SimInputError(f"{path}: {exc.path}: {exc.problem}") from None


def world_from_dict(data: Mapping[str, Any]) -> LoadedWorld:
    """Check a parsed world mapping. Raises ``_FieldError`` (no file name) on a problem."""
    _check_keys(data, "", required=("version", "name", "origin", "nodes", "start_m", "end_m"),
                optional=("radio", "aircraft", "noise_sources"))  # fmt: skip
    version = _to_int(data["version"], "version")
    if version != 1:
        raise _FieldError("version", f"unsupported version {version} (this ferry reads 1)")
    world = World(
        name=_to_string(data["name"], "name"),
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
            {"id": n.id, "position_m": list(n.position_m), "dipole": list(n.dipole),
             "req_bits": n.req_bits}
            for n in world.nodes
        ],  # fmt: skip
        "noise_sources": [
            {"position_m": list(s.position_m), "power_w": s.power_w} for s in world.noise_sources
        ],
    }


def dump_world(world: World, origin: GeoOrigin, path: str | Path, *, header: str = "") -> None:
    """Write a world file (``header`` lines become ``#`` comments); same input, same bytes."""
    Path(path).write_text(yaml_text(world_to_dict(world, origin), header=header), encoding="utf-8")


def yaml_text(data: Mapping[str, Any], *, header: str = "") -> str:
    """YAML a person can read: block mappings, ``[x, y]`` lists, floats that load as floats.

    ``header`` lines become ``#`` comments at the top. Deterministic: keys keep their order.
    """
    comment = "".join(f"# {line}".rstrip() + "\n" for line in header.splitlines())
    return comment + yaml.dump(data, Dumper=_Dumper, sort_keys=False, width=100)


def _section(cls: type[Any], data: object, path: str) -> Any:
    """A RadioSpec/AircraftSpec from a mapping of its fields, each checked like its default."""
    if data is None:
        return cls()
    fields = {f.name: f.default for f in dataclasses.fields(cls)}
    _check_keys(data, path, optional=tuple(fields))
    values = {}
    for key, value in data.items():
        where, default = f"{path}.{key}", fields[key]
        if isinstance(default, bool):
            values[key] = _to_bool(value, where)
        else:
            lo, lo_open, hi = _RANGES.get(key, (0.0, True, None))
            values[key] = _to_number(value, where, lo=lo, lo_open=lo_open, hi=hi)
    return cls(**values)


def _nodes(data: object) -> tuple[NodeTruth, ...]:
    if not isinstance(data, list):
        raise _FieldError("nodes", f"expected a list of nodes, got {_kind(data)}")
    if not data:
        raise _FieldError("nodes", "empty: a world needs at least one node")
    nodes: list[NodeTruth] = []
    first_index: dict[str, int] = {}
    for i, item in enumerate(data):
        where = f"nodes[{i}]"
        _check_keys(item, where, required=("id", "position_m", "dipole", "req_bits"))
        node_id = _to_string(item["id"], f"{where}.id")
        if node_id in first_index:
            first = first_index[node_id]
            raise _FieldError(f"{where}.id", f"duplicate id {node_id!r} (also nodes[{first}])")
        first_index[node_id] = i
        nodes.append(NodeTruth(
            id=node_id,
            position_m=_xy(item["position_m"], f"{where}.position_m"),
            dipole=_unit(item["dipole"], f"{where}.dipole"),
            req_bits=_to_number(item["req_bits"], f"{where}.req_bits", lo=0.0, lo_open=True),
        ))  # fmt: skip
    return tuple(nodes)


def _noise_sources(data: object) -> tuple[NoiseSource, ...]:
    if data is None:
        return ()
    if not isinstance(data, list):
        raise _FieldError("noise_sources", f"expected a list, got {_kind(data)}")
    out = []
    for i, item in enumerate(data):
        where = f"noise_sources[{i}]"
        _check_keys(item, where, required=("position_m", "power_w"))
        x, y, z = _to_vector(item["position_m"], f"{where}.position_m", 3)
        power_w = _to_number(item["power_w"], f"{where}.power_w", lo=0.0)
        out.append(NoiseSource(position_m=(x, y, z), power_w=power_w))
    return tuple(out)


def _unit(value: object, path: str) -> tuple[float, float, float]:
    """Normalise a dipole axis; one already unit to 1e-12 is kept bit for bit (dump -> load)."""
    x, y, z = _to_vector(value, path, 3)
    norm = math.sqrt(x * x + y * y + z * z)
    if norm == 0.0:
        raise _FieldError(path, "zero vector has no direction")
    if abs(norm - 1.0) <= 1e-12:
        return (x, y, z)
    return (x / norm, y / norm, z / norm)


def _origin(data: object) -> GeoOrigin:
    _check_keys(data, "origin", required=("lat_deg", "lon_deg", "alt_m"))
    assert isinstance(data, dict)
    return GeoOrigin(
        lat_deg=_to_number(data["lat_deg"], "origin.lat_deg", lo=-90.0, hi=90.0),
        lon_deg=_to_number(data["lon_deg"], "origin.lon_deg", lo=-180.0, hi=180.0),
        alt_m=_to_number(data["alt_m"], "origin.alt_m", lo=-500.0, hi=10000.0),
    )


def _xy(value: object, path: str) -> tuple[float, float]:
    x, y = _to_vector(value, path, 2)
    return (x, y)


# ---- YAML helpers: twin of ferry_gcs.config.check ----------------------------------------------


class _Dumper(yaml.SafeDumper):
    """Lists of scalars in flow style ``[1.0, 2.0]``, everything else in block style."""


def _represent_list(dumper: _Dumper, data: list[Any]) -> yaml.Node:
    flat = all(not isinstance(v, (list, dict)) for v in data)
    return dumper.represent_sequence("tag:yaml.org,2002:seq", data, flow_style=flat)


_Dumper.add_representer(list, _represent_list)


class _FieldError(Exception):
    def __init__(self, path: str, problem: str) -> None:
        super().__init__(f"{path}: {problem}")
        self.path = path
        self.problem = problem


class _UniqueKeyLoader(yaml.SafeLoader):
    """SafeLoader that refuses a key written twice in one mapping (PyYAML keeps the last)."""


def _construct_unique_mapping(loader: _UniqueKeyLoader, node: yaml.MappingNode) -> dict[Any, Any]:
    seen: set[Any] = set()
    for key_node, _ in node.value:
        key = loader.construct_object(key_node)
        if key in seen:
            raise _FieldError(f"line {key_node.start_mark.line + 1}", f"duplicate key {key!r}")
        seen.add(key)
    return loader.construct_mapping(node)


_UniqueKeyLoader.add_constructor(
    yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _construct_unique_mapping
)


def _read_yaml_mapping(path: Path) -> dict[str, Any]:
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise _FieldError("(file)", f"cannot read: {exc.__class__.__name__}: {exc}") from None
    try:
        data = yaml.load(text, Loader=_UniqueKeyLoader)  # noqa: S506 - a SafeLoader subclass
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        line = f"line {mark.line + 1}" if mark is not None else "(yaml)"
        problem = " ".join(f"{exc.context or ''} {exc.problem or ''}".split())
        raise _FieldError(line, f"YAML syntax error: {problem}") from None
    except yaml.YAMLError as exc:
        raise _FieldError("(yaml)", f"YAML error: {' '.join(str(exc).split())}") from None
    if not isinstance(data, dict):
        kind = "empty" if data is None else type(data).__name__
        raise _FieldError("(top level)", f"expected a mapping of keys, got {kind}")
    return data


def _check_keys(data: object, path: str, *, required: Sequence[str] = (),
                optional: Sequence[str] = ()) -> Mapping[str, Any]:  # fmt: skip
    if not isinstance(data, dict):
        raise _FieldError(path or "(top level)", f"expected a mapping, got {_kind(data)}")
    allowed = set(required) | set(optional)
    for key in data:
        if key not in allowed:
            names = ", ".join(sorted(allowed)) or "none"
            raise _FieldError(_join(path, str(key)), f"unknown key (allowed: {names})")
    for key in required:
        if key not in data:
            raise _FieldError(_join(path, key), "missing required key")
    return data


def _to_number(value: object, path: str, *, lo: float | None = None, hi: float | None = None,
               lo_open: bool = False) -> float:  # fmt: skip
    if isinstance(value, str) and _NUMERIC_LOOKING.match(value):
        raise _FieldError(
            path, f"{value!r} is a string, not a number (YAML 1.1); write {_hint(value)}"
        )
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise _FieldError(path, f"expected a number, got {_kind(value)}")
    x = float(value)
    if not math.isfinite(x):
        raise _FieldError(path, f"must be finite, got {x}")
    if lo is not None and (x < lo or (lo_open and x == lo)):
        raise _FieldError(path, f"must be {'>' if lo_open else '>='} {lo:g}, got {x:g}")
    if hi is not None and x > hi:
        raise _FieldError(path, f"must be <= {hi:g}, got {x:g}")
    return x


def _to_int(value: object, path: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise _FieldError(path, f"expected an integer, got {_kind(value)}")
    return value


def _to_bool(value: object, path: str) -> bool:
    if not isinstance(value, bool):
        raise _FieldError(path, f"expected true or false, got {_kind(value)}")
    return value


def _to_string(value: object, path: str) -> str:
    if not isinstance(value, str):
        raise _FieldError(path, f"expected a string, got {_kind(value)} (quote it)")
    if not value.strip():
        raise _FieldError(path, "must not be empty")
    return value


def _to_vector(value: object, path: str, n: int) -> tuple[float, ...]:
    if not isinstance(value, list):
        raise _FieldError(path, f"expected a list of {n} numbers, got {_kind(value)}")
    if len(value) != n:
        raise _FieldError(path, f"expected {n} numbers, got {len(value)}")
    return tuple(_to_number(v, f"{path}[{i}]") for i, v in enumerate(value))


def _hint(text: str) -> str:
    """``1e6`` -> ``1.0e+6``, ``.5`` -> ``0.5``: a spelling PyYAML reads as a float."""
    mantissa, _, exponent = text.strip().lower().replace("_", "").partition("e")
    sign = "-" if mantissa.startswith("-") else ""
    whole, _, frac = mantissa.lstrip("+-").partition(".")
    body = f"{sign}{whole or '0'}.{frac or '0'}"
    if not exponent:
        return body
    exp_sign = "-" if exponent.startswith("-") else "+"
    return f"{body}e{exp_sign}{exponent.lstrip('+-')}"


def _kind(value: object) -> str:
    if value is None:
        return "nothing (null)"
    if isinstance(value, str):
        return f"the string {value!r}"
    names = {bool: "a boolean", dict: "a mapping", list: "a list"}
    return names.get(type(value), type(value).__name__)


def _join(path: str, key: str) -> str:
    return f"{path}.{key}" if path else key
