"""``drca-gcs compare``: fly every encounter set with DRCA, ORCA and no avoidance; table, plots.

Writes ``DIR/compare.md`` (the table), ``DIR/compare.csv`` (every column), ``DIR/compare_*.png``
and, with ``--write FILE``, the ``compare`` section of FILE (BENCHMARKS.md) with the seed and the
command line. The results are data: the exit code is 0 whatever the methods score.
"""

from __future__ import annotations

import argparse
import csv
import os
import time
from pathlib import Path

from gcs.commands.common import EXIT_OK, add_command
from gcs.errors import GcsError

DEFAULT_OUT = Path("out/compare")
EXAMPLES = """\
drca-gcs compare --sets thesis --methods drca,orca,none
drca-gcs compare --sets head_on --methods drca,none --out out/head_on
drca-gcs compare --methods drca,drca_acc,orca,none --out docs/figures --write BENCHMARKS.md
"""


def add_parser(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    parser = add_command(sub, "compare", "compare DRCA, ORCA and no avoidance on encounter sets",
                         EXAMPLES, "Lockstep runs; writes compare.md, compare.csv and PNGs into "
                         f"--out (default {DEFAULT_OUT}); exit 0 whatever the scores.")
    parser.add_argument("--sets", default="",
                        help="comma list of sets or encounters (default: all; see docs/studies.md)")
    parser.add_argument("--methods", default="drca,orca,none",
                        help="comma list of drca, drca_acc (DRCA on the acceleration path), "
                             "drca_barrier, drca_barrier_acc (the barrier maneuver), drca_atl, "
                             "drca_atl_acc (all-turn-left whatever the default), orca, none "
                             "(default drca,orca,none)")
    parser.add_argument("--seed", type=int, default=None, help="seed of the generated encounters")
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT,
                        help=f"directory of the table and figures (default {DEFAULT_OUT})")
    parser.add_argument("--write", type=Path, metavar="FILE",
                        help="update the 'compare' section of this markdown file")
    parser.add_argument("--orca-horizon-s", type=float, default=None,
                        help="ORCA time horizon [s] (default: gcs/sim/orca.py TIME_HORIZON_S)")
    parser.set_defaults(func=run)


def _split(text: str) -> list[str]:
    return [s.strip() for s in text.split(",") if s.strip()]


def run(args: argparse.Namespace) -> int:
    from gcs.sim.lockstep import SimOptions
    from gcs.sim.orca import TIME_HORIZON_S
    from gcs.studies import compare, encounters, plots

    methods = _split(args.methods)
    bad = [m for m in methods if m not in compare.METHODS]
    if not methods or bad:
        raise GcsError(f"--methods: unknown {', '.join(bad) or '(none given)'} "
                       f"(known: {', '.join(compare.METHODS)})")
    horizon_s = TIME_HORIZON_S if args.orca_horizon_s is None else args.orca_horizon_s
    if not horizon_s > 0:
        raise GcsError(f"--orca-horizon-s must be > 0, got {horizon_s}")
    seed = encounters.DEFAULT_SEED if args.seed is None else args.seed
    chosen = encounters.select(_split(args.sets), seed)
    options = SimOptions(orca_time_horizon_s=horizon_s)
    from gcs.commands.progress import RunProgress, enabled

    t0 = time.perf_counter()
    with RunProgress(len(chosen) * len(methods), "compare", enabled(args.quiet)) as progress:
        runs = compare.run_all(chosen, methods, options=options, progress=progress.done)
    wall_s = time.perf_counter() - t0
    rows = [r.row for r in runs]
    table = compare.markdown_table(rows)
    print(table)
    out = args.out
    out.mkdir(parents=True, exist_ok=True)
    (out / "compare.md").write_text(table + "\n")
    _write_csv(out / "compare.csv", rows, compare.COLUMNS)
    figures = [plots.plot_summary(rows, out / "compare_summary.png")]
    for enc in chosen:
        mine = [r for r in runs if r.row["encounter"] == enc.name]
        figures.append(plots.plot_encounter(mine, out / f"compare_{enc.name}.png"))
    if args.write:
        from gcs.studies.report import write_section

        command = _command_line(args, horizon_s, seed)
        write_section(args.write, "compare",
                      _section(table, command, seed, horizon_s, figures, args.write, wall_s))
    return EXIT_OK


def _write_csv(path: Path, rows: list[dict[str, object]], columns: tuple[str, ...]) -> None:
    from gcs.studies.sweep import csv_value

    with path.open("w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=list(columns), extrasaction="ignore")
        writer.writeheader()
        for row in rows:
            writer.writerow({k: csv_value(row.get(k)) for k in columns})


def _command_line(args: argparse.Namespace, horizon_s: float, seed: int) -> str:
    parts = ["drca-gcs compare"]
    if args.sets:
        parts.append(f"--sets {args.sets}")
    parts += [f"--methods {args.methods}", f"--seed {seed}", f"--orca-horizon-s {horizon_s:g}",
              f"--out {args.out}"]
    if args.write:
        parts.append(f"--write {args.write}")
    return " ".join(parts)


def _section(table: str, command: str, seed: int, horizon_s: float, figures: list[Path],
             target: Path, wall_s: float) -> str:
    rel = [os.path.relpath(f, target.parent) for f in figures]
    links = ", ".join(f"[{Path(r).stem.removeprefix('compare_')}]({r})" for r in rel[1:])
    return "\n".join([
        "## Avoidance methods compared (`drca-gcs compare`)",
        "",
        f"Command: `{command}` (encounter seed {seed}; ORCA time horizon {horizon_s:g} s; "
        f"wall time {wall_s:.0f} s on this machine).",
        "Lockstep, quadrotor model, 50 Hz, thesis Table 6.1 parameters for every method "
        "(d_sep 1 m, s_max 1.25 m/s, u_max 5.66 m/s^2, gamma 6 m; ORCA radius d_sep/2). "
        "Metric definitions and the findings: [docs/studies.md](docs/studies.md). "
        "Collisions count pair encounters (a pair that grazes d_sep repeatedly counts each time); "
        "read them with the minimum separation.",
        "",
        table,
        "",
        f"Summary figure: ![summary]({rel[0]})",
        "",
        f"Trajectories per encounter: {links}.",
    ])
