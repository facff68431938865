"""``ferry-gcs``: argparse entry point. The only place that configures logging.

Each subcommand lives in its own module under ``ferry_gcs.commands`` exposing ``HELP``,
``add_arguments(parser)`` and ``main(args) -> int``. Exit codes: 0 success, 1 a run failed,
2 bad usage or bad input (always one clear line, never a traceback), 141 (quietly) when the
reader of stdout went away (``| head``), 130 on Ctrl-C.

The global options (``-v``, ``--log-file``) are accepted before or after the subcommand. Every
long option of a subcommand can also come from the environment, for service managers
(systemd ``Environment=``, compose ``environment:``): ``FERRY_GCS_<OPTION>``, upper case with
dashes as underscores (``--connect`` = ``FERRY_GCS_CONNECT``, ``--quiet`` = ``FERRY_GCS_QUIET=1``);
the command line wins. ``FERRY_GCS_VERBOSE=N`` and ``FERRY_GCS_LOG_FILE`` set the global ones.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import os
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from types import ModuleType

from ferry_gcs import __version__
from ferry_gcs.errors import ConfigError, FerryError

__all__ = ["COMMANDS", "ENV_PREFIX", "build_parser", "main"]

ENV_PREFIX = "FERRY_GCS_"
_TRUE, _FALSE = {"1", "true", "yes", "on"}, {"0", "false", "no", "off", ""}

COMMANDS: dict[str, str] = {
    "demo": "ferry_gcs.commands.demo",
    "run": "ferry_gcs.commands.run",
    "replay": "ferry_gcs.commands.replay",
    "mission": "ferry_gcs.commands.mission",
    "export": "ferry_gcs.commands.export",
    "log": "ferry_gcs.commands.log",
    "validate": "ferry_gcs.commands.validate",
    "tour": "ferry_gcs.commands.tour",
    "experiment": "ferry_gcs.commands.experiment",
}


def _available() -> dict[str, ModuleType]:
    """The command modules that import (each has HELP, add_arguments(parser) and main(args))."""
    modules = {}
    for name, path in COMMANDS.items():
        try:
            modules[name] = importlib.import_module(path)
        except ModuleNotFoundError as exc:
            if exc.name != path:  # a real missing dependency, not a command still to be built
                raise
    return modules


def _global_options(parser: argparse.ArgumentParser, *, after: bool) -> None:
    # After the subcommand the defaults are SUPPRESS, so an option given before it stays.
    parser.add_argument(
        "-v",
        "--verbose",
        action="count",
        default=argparse.SUPPRESS if after else 0,
        help="more log output (-v info, -vv debug)",
    )
    parser.add_argument(
        "--log-file",
        type=Path,
        metavar="FILE",
        default=argparse.SUPPRESS if after else None,
        help="also append the log to FILE (the console keeps its one-line errors)",
    )


def env_option(action: argparse.Action) -> str | None:
    """The environment variable of a long option (``--field-connect`` ->
    ``FERRY_GCS_FIELD_CONNECT``), or None for positionals, help and repeatable options."""
    longs = [o for o in action.option_strings if o.startswith("--")]
    if not longs or isinstance(
        action,
        argparse._HelpAction
        | argparse._AppendAction
        | argparse._CountAction
        | argparse._VersionAction,
    ):
        return None
    return ENV_PREFIX + longs[0][2:].upper().replace("-", "_")


def _env_defaults(parser: argparse.ArgumentParser, env: Mapping[str, str]) -> list[str]:
    """Take option defaults from ``FERRY_GCS_*``; return the problems (reported, exit 2, only
    when this subcommand runs)."""
    problems: list[str] = []
    for action in parser._actions:
        name = env_option(action)
        if name is None or name not in env:
            continue
        text = env[name]
        action.required = False
        if action.nargs == 0:  # store_true / store_false
            if text.strip().lower() not in _TRUE | _FALSE:
                problems.append(f"{name}={text!r}: expected 1/0, true/false, yes/no or on/off")
                continue
            on = text.strip().lower() in _TRUE
            action.default = action.const if on else (not action.const)
            continue
        try:
            value = action.type(text) if callable(action.type) else text
        except (TypeError, ValueError):
            problems.append(f"{name}={text!r}: not a valid {action.dest} value")
            continue
        if action.choices is not None and value not in action.choices:
            problems.append(f"{name}={text!r}: choose from {', '.join(map(str, action.choices))}")
            continue
        action.default = value
    return problems


def build_parser(env: Mapping[str, str] | None = None) -> argparse.ArgumentParser:
    """The full ``ferry-gcs`` parser (tests use it to check the flags docs and compose name).

    ``env`` (default ``os.environ``) supplies ``FERRY_GCS_*`` option defaults.
    """
    env = os.environ if env is None else env
    parser = argparse.ArgumentParser(
        prog="ferry-gcs",
        description=(
            "ferry ground station: learn data-ferry tours over MAVLink, in the lab, or replay them."
        ),
    )
    parser.add_argument("--version", action="version", version=f"ferry-gcs {__version__}")
    _global_options(parser, after=False)
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name, module in _available().items():
        p = sub.add_parser(name, help=module.HELP, description=module.HELP)
        module.add_arguments(p)
        _global_options(p, after=True)
        p.set_defaults(_main=module.main, _env_problems=_env_defaults(p, env))
    if env.get(ENV_PREFIX + "VERBOSE", "").strip():
        try:
            parser.set_defaults(verbose=int(env[ENV_PREFIX + "VERBOSE"]))
        except ValueError:
            parser.error(f"{ENV_PREFIX}VERBOSE={env[ENV_PREFIX + 'VERBOSE']!r}: expected a count")
    if env.get(ENV_PREFIX + "LOG_FILE"):
        parser.set_defaults(log_file=Path(env[ENV_PREFIX + "LOG_FILE"]))
    return parser


def configure_logging(verbose: int, log_file: Path | None) -> logging.Handler | None:
    """Console log at WARNING (INFO with -v, DEBUG with -vv); ``log_file`` gets the same lines
    with a timestamp, appended. Returns the file's handler (None without one)."""
    level = logging.WARNING - 10 * min(verbose, 2)
    handlers: list[logging.Handler] = [logging.StreamHandler()]
    if log_file is not None:
        try:
            file_handler = logging.FileHandler(log_file, encoding="utf-8")
        except OSError as exc:
            raise ConfigError(
                f"{log_file}: --log-file: cannot open: {exc.strerror or exc}"
            ) from exc
        file_handler.setFormatter(
            logging.Formatter("%(asctime)s %(levelname)s %(name)s: %(message)s")
        )
        handlers.append(file_handler)
    handlers[0].setFormatter(logging.Formatter("%(levelname)s %(name)s: %(message)s"))
    logging.basicConfig(level=level, handlers=handlers, force=True)
    return handlers[1] if log_file is not None else None


def _fail(text: str, file_handler: logging.Handler | None) -> None:
    """The one-line error on stderr, and in the log file when there is one."""
    print(f"ferry-gcs: error: {text}", file=sys.stderr)
    if file_handler is not None:
        file_handler.emit(
            logging.LogRecord("ferry_gcs", logging.ERROR, __file__, 0, text, None, None)
        )


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``ferry-gcs``; return the exit code (141 when stdout's reader went away)."""
    try:
        code = _main(argv)
        sys.stdout.flush()  # inside the try: a reader gone away fails here, not at exit
    except BrokenPipeError:
        return _quiet_broken_pipe()
    return code


def _quiet_broken_pipe() -> int:
    # ``ferry-gcs log RUN | head``: stop quietly as a Unix tool does on SIGPIPE (exit 128 + 13).
    # stdout goes to /dev/null so the interpreter's own flush at exit cannot fail again.
    os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
    return 128 + 13


def _main(argv: Sequence[str] | None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args._env_problems:
        _fail(args._env_problems[0], None)
        return 2
    try:
        file_handler = configure_logging(args.verbose, args.log_file)
    except ConfigError as exc:
        _fail(str(exc), None)
        return 2
    try:
        return int(args._main(args))
    except ConfigError as exc:
        _fail(str(exc), file_handler)
        return 2
    except FerryError as exc:
        _fail(str(exc), file_handler)
        return 1
    except KeyboardInterrupt:
        print("ferry-gcs: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
