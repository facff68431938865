"""``ferry-gcs``: argparse entry point. The only place that configures logging.

Each subcommand lives in its own module under ``ferry_gcs.commands`` exposing ``HELP``,
``add_arguments(parser)`` and ``main(args) -> int``. Exit codes: 0 success, 1 a run failed,
2 bad usage or bad input (always one clear line, never a traceback).
"""

from __future__ import annotations

import argparse
import importlib
import logging
import sys
from collections.abc import Sequence

from ferry_gcs import __version__
from ferry_gcs.errors import ConfigError, FerryError

__all__ = ["COMMANDS", "build_parser", "main"]

COMMANDS: dict[str, str] = {
    "demo": "ferry_gcs.commands.demo",
    "run": "ferry_gcs.commands.run",
    "replay": "ferry_gcs.commands.replay",
    "mission": "ferry_gcs.commands.mission",
    "export": "ferry_gcs.commands.export",
    "validate": "ferry_gcs.commands.validate",
    "tour": "ferry_gcs.commands.tour",
    "experiment": "ferry_gcs.commands.experiment",
}


def _available() -> dict[str, object]:
    modules = {}
    for name, path in COMMANDS.items():
        try:
            modules[name] = importlib.import_module(path)
        except ModuleNotFoundError as exc:
            if exc.name != path:  # a real missing dependency, not a command still to be built
                raise
    return modules


def build_parser() -> argparse.ArgumentParser:
    """The full ``ferry-gcs`` parser (tests use it to check the flags docs and compose name)."""
    parser = argparse.ArgumentParser(
        prog="ferry-gcs",
        description=("ferry ground station: learn data-ferry tours over MAVLink, in the lab, "
                     "or replay them."),
    )
    parser.add_argument("--version", action="version", version=f"ferry-gcs {__version__}")
    parser.add_argument("-v", "--verbose", action="count", default=0, help="more log output")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name, module in _available().items():
        p = sub.add_parser(name, help=module.HELP, description=module.HELP)  # type: ignore[attr-defined]
        module.add_arguments(p)  # type: ignore[attr-defined]
        p.set_defaults(_main=module.main)  # type: ignore[attr-defined]
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``ferry-gcs``; return the exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    level = logging.WARNING - 10 * min(args.verbose, 2)
    logging.basicConfig(level=level, format="%(levelname)s %(name)s: %(message)s")
    try:
        return int(args._main(args))
    except ConfigError as exc:
        print(f"ferry-gcs: error: {exc}", file=sys.stderr)
        return 2
    except FerryError as exc:
        print(f"ferry-gcs: error: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("ferry-gcs: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
