"""``drca-gcs export LOG --csv OUT`` and ``drca-gcs plot LOG [--overlay LOG2] --out DIR``."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING

from gcs.commands.common import EXIT_OK, add_command

if TYPE_CHECKING:
    from gcs.log.flightlog import FlightLog

EXPORT_EXAMPLES = """\
drca-gcs export logs/scenario1_head_on_lockstep.mcap --csv out/scenario1.csv
"""
PLOT_EXAMPLES = """\
drca-gcs plot logs/scenario1_head_on_lockstep.mcap --out out/scenario1
drca-gcs plot logs/scenario1_head_on_networked.mcap \\
    --overlay logs/scenario1_head_on_lockstep.mcap --out out/cmp
"""


def add_parser(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    export = add_command(sub, "export", "flight log to CSV", EXPORT_EXAMPLES,
                         "One row per vehicle per tick, every field of the tick "
                         "(columns in docs/flight_log.md).")
    export.add_argument("log", type=Path, help="flight log (.mcap)")
    export.add_argument("--csv", type=Path, required=True, metavar="OUT", help="CSV file to write")
    export.set_defaults(func=run_export)

    plot = add_command(sub, "plot", "draw the thesis's figures from flight logs", PLOT_EXAMPLES,
                       "trajectories.png, performance.png, separation.png, speed.png.")
    plot.add_argument("log", type=Path, help="flight log (.mcap)")
    plot.add_argument("--overlay", type=Path, metavar="LOG2",
                      help="second log drawn dashed (e.g. the real flight)")
    plot.add_argument("--out", type=Path, required=True, metavar="DIR",
                      help="directory of the PNG figures")
    plot.set_defaults(func=run_plot)


def _read(path: Path) -> FlightLog:
    from gcs.log.flightlog import read_log

    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such flight log")
    return read_log(path)


def run_export(args: argparse.Namespace) -> int:
    from gcs.log.export import write_csv

    rows = write_csv(_read(args.log), args.csv)
    print(f"{args.csv}: {rows} rows")
    return EXIT_OK


def run_plot(args: argparse.Namespace) -> int:
    from gcs.plot import plot_logs

    logs = [(_read(args.log), args.log.stem)]
    if args.overlay:
        logs.append((_read(args.overlay), args.overlay.stem))
    for path in plot_logs(logs, args.out):
        print(path)
    return EXIT_OK
