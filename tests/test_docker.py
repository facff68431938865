"""docker/ checked without a container engine (none runs on these machines).

What can be checked is: the compose file parses, every command it runs is accepted by the real
CLI parsers, every COPY source exists, and the image installs only what pyproject declares.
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


def _compose() -> dict:
    return yaml.safe_load(COMPOSE.read_text())


def _instructions() -> list[tuple[str, str]]:
    text = re.sub(r"\\\n", " ", DOCKERFILE.read_text())  # join continuation lines
    lines = [ln.strip() for ln in text.splitlines()]
    return [(ln.split(None, 1) + [""])[:2] for ln in lines if ln and not ln.startswith("#")]  # type: ignore[misc]


def test_compose_has_both_services_a_volume_and_a_port() -> None:
    spec = _compose()
    assert set(spec["services"]) == {"sitl", "gcs"}
    assert "runs" in spec["volumes"]
    assert any(v.startswith("runs:") for v in spec["services"]["gcs"]["volumes"])
    assert "14550/udp" in spec["services"]["gcs"]["expose"]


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


def test_every_copy_source_exists() -> None:
    copies = [rest for op, rest in _instructions() if op == "COPY"]
    assert copies
    for rest in copies:
        *sources, _dest = shlex.split(rest)
        for src in sources:
            assert (ROOT / src).exists(), src


def test_image_installs_only_what_pyproject_declares() -> None:
    runs = [rest for op, rest in _instructions() if op == "RUN" and "pip" in rest]
    assert runs, "the image must install the project"
    extras = set(tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
                 ["optional-dependencies"])
    for cmd in runs:
        targets = [t for t in shlex.split(cmd) if not t.startswith("-")][2:]  # after 'pip install'
        for target in targets:
            m = re.fullmatch(r"\.(?:\[([\w,]+)\])?", target)
            assert m, f"installs something pyproject does not declare: {target}"
            assert set((m.group(1) or "").split(",")) - {""} <= extras


def test_runs_as_a_non_root_user() -> None:
    users = [rest for op, rest in _instructions() if op == "USER"]
    assert users and users[-1] not in {"root", "0"}
