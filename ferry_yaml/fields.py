"""Small checking helpers for ferry's YAML files: YAML in, checked Python values out.

Every helper takes the dotted path of the value it checks and raises ``FieldError(path, problem)``;
each loader adds the file name and turns it into its own one-line error
``FILE: path.to.field: problem`` (``ConfigError`` for missions, ``SimInputError`` for worlds).
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import yaml

__all__ = [
    "FieldError",
    "check_keys",
    "describe",
    "looks_like",
    "read_yaml_mapping",
    "swapped_hint",
    "to_bool",
    "to_int",
    "to_number",
    "to_string",
    "to_vector",
    "yaml_text",
]

# PyYAML follows YAML 1.1: `1e6`, `1.0e6` and `.5e3` are strings there, not numbers.
_NUMERIC_LOOKING = re.compile(r"^\s*[-+]?(\d[\d_]*\.?\d*|\.\d+)([eE][-+]?\d+)?\s*$")


class FieldError(Exception):
    """A value at a dotted path is wrong; carries ``path`` and ``problem``."""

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
            line = key_node.start_mark.line + 1
            raise FieldError(f"line {line}", f"duplicate key {key!r}")
        seen.add(key)
    return loader.construct_mapping(node)


_UniqueKeyLoader.add_constructor(
    yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _construct_unique_mapping
)


def read_yaml_mapping(path: Path) -> dict[str, Any]:
    """Parse a YAML file that must hold one mapping at its top level.

    Raises ``FieldError`` with path ``line N`` for syntax errors (PyYAML's message, one line)
    and with path ``(top level)`` for an empty file or a non-mapping document.
    """
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise FieldError("(file)", f"cannot read: {exc.__class__.__name__}: {exc}") from None
    try:
        data = yaml.load(text, Loader=_UniqueKeyLoader)
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        line = f"line {mark.line + 1}" if mark is not None else "(yaml)"
        problem = " ".join(f"{exc.context or ''} {exc.problem or ''}".split())
        raise FieldError(line, f"YAML syntax error: {problem}") from None
    except yaml.YAMLError as exc:
        raise FieldError("(yaml)", f"YAML error: {' '.join(str(exc).split())}") from None
    if not isinstance(data, dict):
        kind = "empty" if data is None else type(data).__name__
        raise FieldError("(top level)", f"expected a mapping of keys, got {kind}")
    return data


class _Dumper(yaml.SafeDumper):
    """Lists of scalars in flow style ``[1.0, 2.0]``, everything else in block style."""


def _represent_list(dumper: _Dumper, data: list[Any]) -> yaml.Node:
    flat = all(not isinstance(v, (list, dict)) for v in data)
    return dumper.represent_sequence("tag:yaml.org,2002:seq", data, flow_style=flat)


_Dumper.add_representer(list, _represent_list)


def yaml_text(data: Mapping[str, Any], *, header: str = "") -> str:
    """YAML a person can read: block mappings, ``[x, y]`` lists, floats that load as floats.

    ``header`` lines become ``#`` comments at the top. Deterministic: keys keep their order.
    """
    comment = "".join(f"# {line}".rstrip() + "\n" for line in header.splitlines())
    return comment + yaml.dump(data, Dumper=_Dumper, sort_keys=False, width=100)


def check_keys(
    data: object, path: str, *, required: Sequence[str] = (), optional: Sequence[str] = ()
) -> Mapping[str, Any]:
    """Require a mapping with all ``required`` keys and no keys outside ``required + optional``."""
    where = path or "(top level)"
    if not isinstance(data, dict):
        raise FieldError(where, f"expected a mapping, got {describe(data)}")
    allowed = set(required) | set(optional)
    for key in data:
        if key not in allowed:
            names = ", ".join(sorted(allowed)) or "none"
            raise FieldError(_join(path, str(key)), f"unknown key (allowed: {names})")
    for key in required:
        if key not in data:
            raise FieldError(_join(path, key), "missing required key")
    return data


def to_number(
    value: object,
    path: str,
    *,
    lo: float | None = None,
    hi: float | None = None,
    lo_open: bool = False,
    allow_inf: bool = False,
) -> float:
    """A real number (int or float, never bool), finite unless ``allow_inf``, within [lo, hi]."""
    if isinstance(value, str) and _NUMERIC_LOOKING.match(value):
        raise FieldError(
            path, f"{value!r} is a string, not a number (YAML 1.1); write {_hint(value)}"
        )
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise FieldError(path, f"expected a number, got {describe(value)}")
    x = float(value)
    if math.isnan(x) or (math.isinf(x) and not allow_inf):
        raise FieldError(path, f"must be finite, got {x}")
    if lo is not None and (x < lo or (lo_open and x == lo)):
        raise FieldError(path, f"must be {'>' if lo_open else '>='} {lo:g}, got {x:g}")
    if hi is not None and x > hi:
        raise FieldError(path, f"must be <= {hi:g}, got {x:g}")
    return x


def to_int(value: object, path: str, *, lo: int | None = None) -> int:
    """An integer (never bool, never a float), at least ``lo``."""
    if isinstance(value, bool) or not isinstance(value, int):
        if isinstance(value, str) and _NUMERIC_LOOKING.match(value):
            raise FieldError(path, f"expected an integer, got the string {value!r}")
        raise FieldError(path, f"expected an integer, got {describe(value)}")
    if lo is not None and value < lo:
        raise FieldError(path, f"must be >= {lo}, got {value}")
    return value


def to_bool(value: object, path: str) -> bool:
    """A YAML boolean (true/false)."""
    if not isinstance(value, bool):
        raise FieldError(path, f"expected true or false, got {describe(value)}")
    return value


def to_string(value: object, path: str) -> str:
    """A non-empty string."""
    if not isinstance(value, str):
        raise FieldError(path, f"expected a string, got {describe(value)} (quote it)")
    if not value.strip():
        raise FieldError(path, "must not be empty")
    return value


def to_vector(value: object, path: str, n: int) -> tuple[float, ...]:
    """A list of exactly ``n`` finite numbers."""
    if not isinstance(value, list):
        raise FieldError(path, f"expected a list of {n} numbers, got {describe(value)}")
    if len(value) != n:
        raise FieldError(path, f"expected {n} numbers, got {len(value)}")
    return tuple(to_number(v, f"{path}[{i}]") for i, v in enumerate(value))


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


def describe(value: object) -> str:
    """How a wrong value reads in an error message: ``the string 'x'``, ``a list``, ...."""
    if value is None:
        return "nothing (null)"
    if isinstance(value, str):
        return f"the string {value!r}"
    names = {bool: "a boolean", dict: "a mapping", list: "a list"}
    return names.get(type(value), type(value).__name__)


def _join(path: str, key: str) -> str:
    return f"{path}.{key}" if path else key


_WORLD_KEYS = frozenset({"radio", "aircraft", "noise_sources"})
_WORLD_NODE_KEYS = frozenset({"position_m", "dipole"})
_MISSION_KEYS = frozenset(
    {
        "altitude_m",
        "reference_factor",
        "d_max_m",
        "d_hardmax_m",
        "loiter_radius_m",
        "learner",
        "order",
        "geofence",
        "world",
        "reward",
    }
)
_MISSION_NODE_KEYS = frozenset({"assumed_position_m"})


def looks_like(data: Any) -> str | None:
    """``"world"`` or ``"mission"`` when a parsed file has a key only that kind has, else None
    (both kinds share version, name, origin, start_m, end_m, nodes)."""
    if not isinstance(data, dict):
        return None
    nodes = data.get("nodes")
    node_keys = (
        set().union(*(n for n in nodes if isinstance(n, dict)))
        if isinstance(nodes, list)
        else set()
    )
    if _WORLD_KEYS & set(data) or _WORLD_NODE_KEYS & node_keys:
        return "world"
    if _MISSION_KEYS & set(data) or _MISSION_NODE_KEYS & node_keys:
        return "mission"
    return None


def swapped_hint(data: Any, expected: str) -> str:
    """ " (a mission file, not a world: arguments swapped?)" when ``data`` is plainly the other
    kind of file than ``expected``; "" otherwise."""
    kind = looks_like(data)
    if kind is None or kind == expected:
        return ""
    return f" (this is a {kind} file, not a {expected}: arguments swapped?)"
