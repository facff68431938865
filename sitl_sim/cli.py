"""``ferry-sitl``: the simulator's argparse entry point (serve, field, generate).

Each subcommand lives in ``sitl_sim.commands.<name>`` exposing ``HELP``, ``add_arguments(parser)``
and ``main(args) -> int``. Exit codes: 0 success, 1 failure, 2 bad usage or bad input, 141
(quietly) when the reader of stdout went away (``| head``), 130 on Ctrl-C.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import os
import sys
from collections.abc import Sequence
from types import ModuleType

from sitl_sim import SimError, SimInputError, __version__

__all__ = ["COMMANDS", "build_parser", "main"]

COMMANDS: dict[str, str] = {
    "serve": "sitl_sim.commands.serve",
    "field": "sitl_sim.commands.field",
    "generate": "sitl_sim.commands.generate",
}


def _available() -> dict[str, ModuleType]:
    """The command modules that import (each has HELP, add_arguments(parser) and main(args))."""
    modules = {}
    for name, path in COMMANDS.items():
        try:
            modules[name] = importlib.import_module(path)
        except ModuleNotFoundError as exc:
            if exc.name != path:
                raise
    return modules


def build_parser() -> argparse.ArgumentParser:
    """The full ``ferry-sitl`` parser."""
    parser = argparse.ArgumentParser(
        prog="ferry-sitl",
        description="ferry SITL: the paper's aircraft, ferry radio and sensor nodes behind "
        "MAVLink.",
    )
    parser.add_argument("--version", action="version", version=f"ferry-sitl {__version__}")
    parser.add_argument("-v", "--verbose", action="count", default=0, help="more log output")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name, module in _available().items():
        p = sub.add_parser(name, help=module.HELP, description=module.HELP)
        module.add_arguments(p)
        # also after the subcommand (SUPPRESS keeps a -v given before it)
        p.add_argument(
            "-v", "--verbose", action="count", default=argparse.SUPPRESS, help="more log output"
        )
        p.set_defaults(_main=module.main)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``ferry-sitl``; return the exit code (141 when stdout's reader went away)."""
    try:
        code = _main(argv)
        sys.stdout.flush()  # inside the try: a reader gone away fails here, not at exit
    except BrokenPipeError:
        # ``ferry-sitl generate ... | head``: stop quietly as a Unix tool does on SIGPIPE
        # (exit 128 + 13); stdout goes to /dev/null so the final flush cannot fail again.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 128 + 13
    return code


def _main(argv: Sequence[str] | None) -> int:
    args = build_parser().parse_args(argv)
    level = logging.WARNING - 10 * min(args.verbose, 2)
    logging.basicConfig(level=level, format="%(levelname)s %(name)s: %(message)s")
    try:
        return int(args._main(args))
    except SimInputError as exc:
        print(f"ferry-sitl: error: {exc}", file=sys.stderr)
        return 2
    except SimError as exc:
        print(f"ferry-sitl: error: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())
