"""docker/ checked without a container engine (fast, in `make test`).

The compose file parses (with compose's `${VAR:-default}` interpolation), every command it runs is
accepted by the real CLI parsers, every COPY source exists, every package pyproject ships is
copied into the build, and the image installs only what pyproject declares. The image is built
and flown by tests/containers (`make containers-test`, podman).
"""

from __future__ import annotations

import re
import shlex
import tomllib
from pathlib import Path

import yaml

from ferry_gcs.cli import build_parser as gcs_parser
from sitl_sim.cli import build_parser as sitl_parser

ROOT = Path(__file__).resolve().parents[1]
DOCKERFILE = ROOT / "docker" / "Dockerfile"
COMPOSE = ROOT / "docker" / "compose.yaml"
PARSERS = {"ferry-gcs": gcs_parser, "ferry-sitl": sitl_parser}


def _interpolate(value: object, env: dict[str, str]) -> object:
    """Compose's `${VAR:-default}` / `${VAR}` substitution, over the parsed file."""
    if isinstance(value, dict):
        return {k: _interpolate(v, env) for k, v in value.items()}
    if isinstance(value, list):
        return [_interpolate(v, env) for v in value]
    if isinstance(value, str):
        return re.sub(
            r"\$\{(\w+)(?::-([^}]*))?\}", lambda m: env.get(m.group(1)) or (m.group(2) or ""), value
        )
    return value


def _compose(env: dict[str, str] | None = None) -> dict:
    return _interpolate(yaml.safe_load(COMPOSE.read_text()), env or {})  # type: ignore[return-value]


def _instructions() -> list[tuple[str, str]]:
    text = re.sub(r"\\\n", " ", DOCKERFILE.read_text())  # join continuation lines
    lines = [ln.strip() for ln in text.splitlines()]
    return [(ln.split(None, 1) + [""])[:2] for ln in lines if ln and not ln.startswith("#")]  # type: ignore[misc]


def test_compose_has_both_services_a_volume_and_a_port() -> None:
    spec = _compose()
    assert set(spec["services"]) == {"sitl", "gcs"}
    assert "runs" in spec["volumes"]
    assert "runs:/runs" in spec["services"]["gcs"]["volumes"]
    assert "14550/udp" in spec["services"]["gcs"]["expose"]


def test_ferry_runs_puts_the_run_folder_on_the_host() -> None:
    spec = _compose({"FERRY_RUNS": "/srv/ferry-runs"})
    assert spec["services"]["gcs"]["volumes"] == ["/srv/ferry-runs:/runs"]
    out = spec["services"]["gcs"]["command"]
    assert out[out.index("--out") + 1].startswith("/runs/")


def test_every_compose_command_parses_with_the_real_cli() -> None:
    for name, service in _compose()["services"].items():
        argv = service["command"]
        assert argv[0] in PARSERS, name
        args = PARSERS[argv[0]]().parse_args(argv[1:])  # SystemExit (exit 2) fails the test
        assert args.command == argv[1]


def test_compose_paths_exist_in_the_image_layout() -> None:
    # /opt/ferry/missions/... in the image is ROOT/missions/... here (COPY missions ./missions).
    for service in _compose()["services"].values():
        for arg in service["command"]:
            if arg.startswith("/opt/ferry/"):
                assert (ROOT / arg.removeprefix("/opt/ferry/")).exists(), arg


def _stages() -> list[list[tuple[str, str]]]:
    stages: list[list[tuple[str, str]]] = []
    for op, rest in _instructions():
        if op == "FROM":
            stages.append([])
        if stages:
            stages[-1].append((op, rest))
    return stages


def _context_copies() -> list[list[str]]:
    """COPY sources taken from the build context (not --from another stage)."""
    copies = [shlex.split(rest) for op, rest in _instructions() if op == "COPY"]
    return [c[:-1] for c in copies if not c[0].startswith("--from=")]


def test_every_copy_source_exists() -> None:
    assert _context_copies()
    for sources in _context_copies():
        for src in sources:
            assert (ROOT / src).exists(), src


def test_every_package_pyproject_ships_is_copied_into_the_build() -> None:
    find = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"]
    packages = {p.rstrip("*") for p in find["find"]["include"]}
    copied = {src for sources in _context_copies() for src in sources}
    assert packages <= copied
    assert {"pyproject.toml", "README.md"} <= copied  # the build reads both


def test_base_is_an_argument_defaulting_to_the_public_python() -> None:
    args = dict(rest.split("=", 1) for op, rest in _instructions() if op == "ARG" and "=" in rest)
    assert args["BASE"] == "python:3.11-slim"
    assert [rest.split()[0] for op, rest in _instructions() if op == "FROM"] == ["${BASE}"] * 2


def test_image_installs_only_what_pyproject_declares() -> None:
    build, _run = _stages()
    pips = [rest for op, rest in build if op == "RUN" and "pip" in rest]
    assert pips, "the build stage must install the project"
    installs = re.findall(r"pip install ([^&;]+)", " ".join(pips))
    targets = [t for cmd in installs for t in shlex.split(cmd) if not t.startswith("-")]
    # the project's own wheel (built from `.` with --no-deps) with the EXTRAS argument
    assert targets == ["$(ls /tmp/dist/ferry-*.whl)[${EXTRAS}]"]
    # at the versions CI verified (the file is in the context: the COPY test checks sources)
    assert all("--constraint=constraints.txt" in shlex.split(cmd) for cmd in installs)
    assert re.search(r"pip wheel --no-deps --wheel-dir /tmp/dist \.(?:\s|$)", " ".join(pips))
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    extras = project["optional-dependencies"]
    args = dict(rest.split("=", 1) for op, rest in build if op == "ARG" and "=" in rest)
    default = args["EXTRAS"]
    # plot: every run draws learning.png and trajectory.png; numba (fast) is the lab's only
    assert set(default.split(",")) == {"plot"} and "plot" in extras


def test_the_run_stage_installs_nothing_and_sees_no_build_secret() -> None:
    _build, run = _stages()
    assert ("COPY", "--from=build /opt/ferry/venv /opt/ferry/venv") in run
    for op, rest in run:
        assert "pip" not in rest and "secret" not in rest and "PIP_CERT" not in rest, (op, rest)


def test_runs_as_a_non_root_user() -> None:
    users = [rest for op, rest in _instructions() if op == "USER"]
    assert users and users[-1] not in {"root", "0"}
