"""drca-gcs: the ground station's command line (subcommands in gcs/commands/).

Exit codes: 0 ok; 1 the run finished but did not complete its mission or had a collision; 2 bad
input or a vehicle that does not answer (one line on stderr, nothing flies); 130 interrupted
(Ctrl-C) after every vehicle held and landed. docs/cli.md lists every command.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from gcs.commands.common import EXIT_BAD_INPUT, EXIT_INTERRUPTED, EXIT_OK, add_verbosity
from gcs.errors import GcsError
from gcs.logging_setup import setup_logging

COMMAND_MODULES = ("gcs.commands.check", "gcs.commands.sim", "gcs.commands.run",
                   "gcs.commands.preflight", "gcs.commands.logs", "gcs.commands.compare",
                   "gcs.commands.sweep", "gcs.commands.dashboard", "gcs.commands.watch",
                   "gcs.commands.serve", "gcs.commands.fleet")
EXAMPLES = """\
examples:
  drca-gcs check missions/scenario1_head_on.mission
  drca-gcs sim missions/scenario1_head_on.mission --lockstep --json
  drca-gcs sim missions/scenario1_head_on.mission          # sitl-mock + daemon, real time
  drca-gcs run --config config/lab.toml -v
  drca-gcs run --config config/lab.toml -v --log-format json   # JSON lines on stderr
  drca-gcs COMMAND --help                                  # options and examples of a command
"""


class _Parser(argparse.ArgumentParser):
    """argparse that reports a bad flag in one line and exits 2."""

    def error(self, message: str) -> None:  # type: ignore[override]
        where = self.prog.removeprefix("drca-gcs").strip()
        _fail(f"{where + ': ' if where else ''}{message} (see {self.prog} --help)")
        raise SystemExit(EXIT_BAD_INPUT)


def _fail(message: str) -> int:
    print(f"drca-gcs: error: {message}", file=sys.stderr)
    return EXIT_BAD_INPUT


def version() -> str:
    from importlib.metadata import PackageNotFoundError
    from importlib.metadata import version as dist_version

    try:
        return dist_version("drca-gcs")
    except PackageNotFoundError:
        return "unknown (not installed)"


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="drca-gcs", epilog=EXAMPLES,
                     formatter_class=argparse.RawDescriptionHelpFormatter,
                     description="DRCA ground station: keeps a fleet of multirotors apart "
                                 "(Lalish & Morgansen's DRCA, 50 Hz, MAVLink).")
    parser.add_argument("--version", action="version", version=f"drca-gcs {version()}")
    add_verbosity(parser, default=None)
    sub = parser.add_subparsers(dest="command", parser_class=_Parser, metavar="COMMAND")
    for name in COMMAND_MODULES:
        importlib.import_module(name).add_parser(sub)
    return parser


def _subparsers(parser: argparse.ArgumentParser
                ) -> argparse._SubParsersAction[argparse.ArgumentParser]:
    return next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))


def _leaves(group: BaseExceptionGroup) -> list[BaseException]:
    out: list[BaseException] = []
    for exc in group.exceptions:
        out += _leaves(exc) if isinstance(exc, BaseExceptionGroup) else [exc]
    return out


def _one_line(exc: BaseException) -> str | None:
    """The one-line message of a user-facing error, or None for a bug (keep the traceback)."""
    if isinstance(exc, GcsError):
        return str(exc)
    if isinstance(exc, FileNotFoundError) and exc.filename is None:
        return str(exc)
    if isinstance(exc, OSError):
        name = f"{exc.filename}: " if exc.filename else ""
        return f"{name}{exc.strerror or exc}"
    if type(exc).__module__.startswith("zenoh"):
        return f"zenoh: {str(exc).partition(' at /')[0]}"
    return None


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``drca-gcs`` console script; returns the exit code."""
    parser = build_parser()
    try:
        args, extra = parser.parse_known_args(argv)
        if extra:        # blamed on the subcommand, whose --help lists what it takes
            command = _subparsers(parser).choices.get(args.command, parser)
            command.error(f"unrecognized arguments: {' '.join(extra)}")
    except SystemExit as exc:
        return int(exc.code or 0)
    if args.command is None:
        parser.print_help(sys.stderr)
        return EXIT_BAD_INPUT
    if args.log_format == "json":     # JSON lines only on stderr: no live display between them
        args.quiet = True
    setup_logging(args.verbose, args.log_format)
    try:
        return int(args.func(args))
    except SystemExit as exc:
        return int(exc.code or 0)
    except KeyboardInterrupt:
        print("drca-gcs: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except BaseExceptionGroup as group:
        leaves = _leaves(group)
        if any(isinstance(e, KeyboardInterrupt) for e in leaves):
            return EXIT_INTERRUPTED
        messages = [m for m in map(_one_line, leaves) if m is not None]
        if len(messages) != len(leaves):
            raise
        return _fail(messages[0])
    except Exception as exc:
        message = _one_line(exc)
        if message is None:
            raise
        return _fail(message)


if __name__ == "__main__":
    sys.exit(main() or EXIT_OK)
