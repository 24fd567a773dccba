"""``drca-gcs sweep MISSION --param eps=0.2:1.6:0.2 [--param ...] [--delay 0:3:0.2]``.

Parameter sensitivity (one or two quantities at a time) and command-delay injection, as the
thesis's section 5.2.5 did by hand. Writes a CSV with one row per point (rejected points carry the
broken rule), figures into ``--out`` and, with ``--write FILE``, a section of FILE. The mission's
arrive timeouts are raised to the study window (gcs/studies/encounters.py ``with_study_timeouts``)
so that a slow or stuck vehicle is measured rather than aborting the run early.
"""

from __future__ import annotations

import argparse
import csv
import os
from pathlib import Path
from typing import TYPE_CHECKING, Any

from gcs.commands.common import EXIT_OK, add_command
from gcs.errors import GcsError
from gcs.mission.model import Mission

if TYPE_CHECKING:
    from gcs.studies.compare import Run
    from gcs.studies.sweep import Axis

COLUMNS_MD = (("status", "status"), ("collisions", "collisions"),
              ("min_separation_m", "min sep [m]"), ("time_ratio", "time / T"),
              ("extra_path", "extra path"), ("lateral_left_m", "left [m]"),
              ("lateral_right_m", "right [m]"), ("reaction_range_m", "reaction at [m]"),
              ("wrong_side", "wrong side"), ("reversals", "reversals"),
              ("conflict_reentries", "cone re-entries"))


EXAMPLES = """\
drca-gcs sweep missions/scenario3_static_obstacle.mission --param eps=0.2:1.6:0.2 --csv out/eps.csv
drca-gcs sweep missions/scenario3_static_obstacle.mission --delay 0:3:0.5 --csv out/delay.csv
drca-gcs sweep circle_10 --method orca --param orca_tau=1:12:1 --csv out/orca_tau.csv
"""


def add_parser(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    parser = add_command(sub, "sweep", "parameter sensitivity and command-delay sweeps",
                         EXAMPLES, "One CSV row per point (rejected points carry the broken "
                         "rule); figures into --out (default: the CSV's directory).")
    parser.add_argument("mission", type=Path,
                        help="mission file, or a generated encounter's name (e.g. circle_10)")
    parser.add_argument("--param", action="append", default=[], metavar="NAME=RANGE",
                        help="swept quantity, e.g. eps=0.2:1.6:0.2 or dt_rel=0.5,1,2 "
                             "(aliases eps, dt, gamma, d_sep, s_max, u_max; dt_rel, orca_tau)")
    parser.add_argument("--delay", metavar="RANGE", help="command delay [s], e.g. 0:3:0.2")
    parser.add_argument("--method", choices=("drca", "orca", "none"), default="drca",
                        help="avoidance method flown at every point (default drca)")
    parser.add_argument("--path", choices=("velocity", "acceleration"), default="velocity",
                        help="DRCA command path (default: Boeing additive velocity)")
    parser.add_argument("--csv", type=Path, required=True, help="CSV output file")
    parser.add_argument("--out", type=Path, metavar="DIR",
                        help="directory of the figures (default: the CSV's directory)")
    parser.add_argument("--write", type=Path, metavar="FILE",
                        help="update this markdown file's section for this sweep")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from gcs.sim.lockstep import SimOptions
    from gcs.studies import plots, sweep

    specs = list(args.param) + ([f"delay={args.delay}"] if args.delay else [])
    if not specs:
        raise GcsError("sweep: give at least one --param NAME=RANGE or --delay RANGE")
    axes = [sweep.parse_axis(s) for s in specs]
    sweep.points(axes)  # validate the grid before loading anything
    from gcs.commands.progress import RunProgress, enabled

    args.out = args.out or args.csv.parent
    mission = _mission(args.mission)
    with RunProgress(len(sweep.points(axes)), "sweep", enabled(args.quiet)) as progress:
        results = sweep.run_sweep(mission, axes, method=args.method,
                                  base=SimOptions(path=args.path), progress=progress.done)
    columns = sweep.csv_columns(axes)
    args.csv.parent.mkdir(parents=True, exist_ok=True)
    with args.csv.open("w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=columns, extrasaction="ignore")
        writer.writeheader()
        for row, _ in results:
            writer.writerow({k: sweep.csv_value(row.get(k)) for k in columns})
    stem = "sweep_" + "_".join([mission.name, *(a.name for a in axes)])
    if args.method != "drca":
        stem += f"_{args.method}"
    varying = [a for a in axes if len(a.values) > 1] or axes[:1]
    if len(varying) == 1:  # a single-valued axis is a fixed override (e.g. dt held in seconds)
        figures = plots.plot_sweep_1d(varying[0], results, args.out, stem)
    else:
        figures = plots.plot_sweep_2d(varying, results, args.out, stem)
    print(f"wrote {args.csv} and {', '.join(str(f) for f in figures)}")
    if args.write:
        from gcs.studies.report import write_section

        write_section(args.write, stem, _section(args, stem, axes, results, figures))
    return EXIT_OK


def _mission(path: Path) -> Mission:
    """A mission file (study timeouts applied), or a generated encounter by name."""
    from gcs.mission import load_mission
    from gcs.studies.encounters import encounter_sets, select, with_study_timeouts

    if path.is_file():
        return with_study_timeouts(load_mission(path))
    if str(path) in encounter_sets():
        return select([str(path)])[0].mission
    raise FileNotFoundError(f"{path}: no such mission file or encounter name")


def _section(args: argparse.Namespace, stem: str, axes: list[Axis],
             results: list[tuple[dict[str, Any], Run | None]],
             figures: list[Path]) -> str:
    flags = " ".join(f"--param {p}" for p in args.param)
    if args.delay:
        flags += f" --delay {args.delay}"
    command = (f"drca-gcs sweep {args.mission} {flags} --method {args.method} --path {args.path} "
               f"--csv {args.csv} --out {args.out} --write {args.write}")
    names = [a.name for a in axes]
    head = "| " + " | ".join([*names, *(h for _, h in COLUMNS_MD)]) + " |"
    lines = [f"## Sweep {', '.join(names)} on {Path(args.mission).stem} ({args.method})", "",
             f"Command: `{command}`.", f"CSV: `{args.csv}`. Rejected points name the broken "
             "rule in the CSV's `rule` column. Definitions: docs/studies.md.", "",
             head, "|" + "---:|" * (len(names) + len(COLUMNS_MD))]
    for row, _ in results:
        cells = [f"{row[n]:g}" for n in names] + [_cell(row.get(k)) for k, _ in COLUMNS_MD]
        lines.append("| " + " | ".join(cells) + " |")
    rel = [os.path.relpath(f, Path(args.write).parent) for f in figures]
    lines += ["", " ".join(f"![{Path(r).stem}]({r})" for r in rel)]
    return "\n".join(lines)


def _cell(value: object) -> str:
    if value is None or value == "":
        return "-"
    if isinstance(value, float):
        return f"{value:.2f}" if value == value else "-"
    return str(value)
