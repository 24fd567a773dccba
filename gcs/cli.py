"""drca-gcs: the ground station's command line (subcommands in gcs/commands/).

Bad input (mission, parameter, flag, file) prints one line to stderr and exits 2 before anything
flies. Exit codes: 0 ok; 1 the run finished but did not complete its mission or had a collision;
2 bad input. docs/cli.md lists every command.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from gcs.commands.common import EXIT_BAD_INPUT
from gcs.errors import GcsError

COMMAND_MODULES = ("gcs.commands.sim", "gcs.commands.check", "gcs.commands.logs",
                   "gcs.commands.run", "gcs.commands.compare", "gcs.commands.sweep",
                   "gcs.commands.preflight", "gcs.commands.dashboard", "gcs.commands.watch")


class _Parser(argparse.ArgumentParser):
    """argparse that reports a bad flag in one line and exits 2."""

    def error(self, message: str) -> None:  # type: ignore[override]
        _fail(f"{self.prog}: {message}")
        raise SystemExit(EXIT_BAD_INPUT)


def _fail(message: str) -> int:
    print(f"drca-gcs: error: {message}", file=sys.stderr)
    return EXIT_BAD_INPUT


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="drca-gcs", description="DRCA ground station")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    for name in COMMAND_MODULES:
        importlib.import_module(name).add_parser(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``drca-gcs`` console script; returns the exit code."""
    try:
        args = build_parser().parse_args(argv)
        return int(args.func(args))
    except SystemExit as exc:
        return int(exc.code or 0)
    except (GcsError, FileNotFoundError) as exc:
        return _fail(str(exc))


if __name__ == "__main__":
    sys.exit(main())
