"""Subcommands of ``drca-gcs``: each module has ``add_parser(subparsers)`` setting ``func``.

``func(args) -> int`` returns the exit code; raising GcsError (or ParamError) makes the CLI print
one line and exit 2. Add a command by adding a module to ``gcs.cli.COMMAND_MODULES``.
"""
