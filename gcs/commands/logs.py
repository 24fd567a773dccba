"""``drca-gcs export LOG --csv OUT`` and ``drca-gcs plot LOG [--overlay LOG2] --out DIR``."""

from __future__ import annotations

import argparse
from pathlib import Path

from gcs.commands.common import EXIT_OK


def add_parser(sub: argparse._SubParsersAction) -> None:
    export = sub.add_parser("export", help="flight log to CSV")
    export.add_argument("log", type=Path)
    export.add_argument("--csv", type=Path, required=True, metavar="OUT")
    export.set_defaults(func=run_export)

    plot = sub.add_parser("plot", help="draw the thesis's figures from flight logs")
    plot.add_argument("log", type=Path)
    plot.add_argument("--overlay", type=Path, help="second log drawn dashed (e.g. flight)")
    plot.add_argument("--out", type=Path, required=True, metavar="DIR")
    plot.set_defaults(func=run_plot)


def run_export(args: argparse.Namespace) -> int:
    from gcs.log.export import write_csv
    from gcs.log.flightlog import read_log

    rows = write_csv(read_log(args.log), args.csv)
    print(f"{args.csv}: {rows} rows")
    return EXIT_OK


def run_plot(args: argparse.Namespace) -> int:
    from gcs.log.flightlog import read_log
    from gcs.plot import plot_logs

    logs = [(read_log(args.log), args.log.stem)]
    if args.overlay:
        logs.append((read_log(args.overlay), args.overlay.stem))
    for path in plot_logs(logs, args.out):
        print(path)
    return EXIT_OK
