"""The import rules (docs/ARCHITECTURE.md "Import rules (tested)"), enforced on the source text
(ast), so a violation fails CI.

- The pure packages (``sitl_sim.core``, ``ferry_gcs.learning``) import no I/O, clock or logging.
- ``ferry_gcs`` outside ``experiments`` never imports ``sitl_sim`` (the learner is model-free).
- ``sitl_sim`` never imports ``ferry_gcs``.
- Only ``ferry_gcs.mavlink`` imports pymavlink on the GCS side.
- Only ``sitl_sim/core/compiled*`` imports numba (an optional extra: everything else, the numpy
  path of ``fly_tours`` included, must work without it).
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PURE = ["sitl_sim/core", "ferry_gcs/learning"]
FORBIDDEN_IN_PURE = {
    "pymavlink",
    "yaml",
    "socket",
    "logging",
    "time",
    "torch",
    "random",
    "ferry_dialect",
    "subprocess",
    "threading",
    "asyncio",
}


def _imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(), filename=str(path))
    names: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module)
    return names


def _files(folder: str) -> list[Path]:
    return sorted((ROOT / folder).rglob("*.py"))


def _top(name: str) -> str:
    return name.split(".")[0]


@pytest.mark.parametrize("folder", PURE)
def test_pure_packages_do_no_io(folder: str) -> None:
    files = _files(folder)
    assert files, f"{folder} has no modules"
    bad = {
        f"{p.relative_to(ROOT)}: {n}"
        for p in files
        for n in _imports(p)
        if _top(n) in FORBIDDEN_IN_PURE
    }
    assert not bad, sorted(bad)


def test_learning_never_imports_the_simulator() -> None:
    bad = []
    for p in _files("ferry_gcs"):
        if "experiments" in p.relative_to(ROOT).parts:
            continue
        bad += [f"{p.relative_to(ROOT)}: {n}" for n in _imports(p) if _top(n) == "sitl_sim"]
    assert not bad, bad


def test_simulator_never_imports_the_gcs() -> None:
    bad = [
        f"{p.relative_to(ROOT)}: {n}"
        for p in _files("sitl_sim")
        for n in _imports(p)
        if _top(n) == "ferry_gcs"
    ]
    assert not bad, bad


def test_only_the_mavlink_edge_imports_pymavlink_on_the_gcs_side() -> None:
    bad = []
    for p in _files("ferry_gcs"):
        parts = p.relative_to(ROOT).parts
        if "mavlink" in parts:
            continue
        bad += [f"{p.relative_to(ROOT)}: {n}" for n in _imports(p) if _top(n) == "pymavlink"]
    assert not bad, bad


def _is_compiled_kernel(p: Path) -> bool:
    rel = p.relative_to(ROOT)
    return rel.parts[:2] == ("sitl_sim", "core") and rel.parts[2].startswith("compiled")


def test_only_the_compiled_kernel_imports_numba() -> None:
    files = [
        p
        for folder in ("sitl_sim", "ferry_gcs", "ferry_yaml", "ferry_dialect")
        for p in _files(folder)
    ]
    users = {str(p.relative_to(ROOT)) for p in files if "numba" in map(_top, _imports(p))}
    bad = {u for u in users if not _is_compiled_kernel(ROOT / u)}
    assert not bad, sorted(bad)
    # The rule is live: the kernel is found and does import numba.
    assert "sitl_sim/core/compiled.py" in users


def test_checker_sees_a_violation(tmp_path: Path) -> None:
    # The rule must be able to fail: a module importing socket is caught.
    bad = tmp_path / "bad.py"
    bad.write_text("import socket\nfrom time import monotonic\n")
    assert {"socket", "time"} <= {_top(n) for n in _imports(bad)}


@pytest.mark.parametrize("folder", ["ferry_yaml", "ferry_dialect"])
def test_neutral_packages_belong_to_neither_side(folder: str) -> None:
    bad = [
        f"{p.relative_to(ROOT)}: {n}"
        for p in _files(folder)
        for n in _imports(p)
        if _top(n) in {"ferry_gcs", "sitl_sim"}
    ]
    assert not bad, bad
