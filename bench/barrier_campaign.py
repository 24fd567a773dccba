"""Seeded campaign of random encounters flown with the barrier maneuver (gcs/studies/campaign.py).

2-30 vehicles per encounter, conflict-free starts, random goals, hovering non-cooperative
obstacles in half of them; quadrotor model, 50 Hz, the chosen command path. Rows are appended
to a JSON-lines file as batches finish (so a long run can be summarized at any time with
``--summarize``); ``--write`` puts the summary in BENCHMARKS.md's ``barrier_campaign`` section.

    .venv/bin/python bench/barrier_campaign.py --encounters 10000 --batch 100 \
        --jsonl docs/figures/barrier_campaign.jsonl [--write BENCHMARKS.md]
    .venv/bin/python bench/barrier_campaign.py --summarize docs/figures/barrier_campaign.jsonl \
        --write BENCHMARKS.md
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from bench.report import write_section
from gcs.core.params import DrcaParams
from gcs.studies.campaign import run_campaign, summarize


def report(rows: list[dict], seed: int, path: str, command: str, wall_s: float | None) -> str:
    s = summarize(rows)
    wall = f"; wall time {wall_s:.0f} s" if wall_s is not None else ""
    return "\n".join([
        "## Barrier maneuver: random-encounter campaign (`bench/barrier_campaign.py`)",
        "",
        f"Command: `{command}` (seed {seed}, {path} path{wall}). Quadrotor model, 50 Hz, "
        "thesis Table 6.1 parameters, maneuver barrier. Encounters: 2-30 vehicles, starts at "
        "rest >= 2 d_sep apart, random goals, 1-3 hovering non-cooperative obstacles in about "
        "half (gcs/studies/campaign.py). Not arrived = not within 6 T_i of the straight-line "
        "time; cause: deadlock (stuck at the end), infeasible (some tick of the vehicle had no "
        "feasible filter: it braked), or still moving (neither: too slow or circling).",
        "",
        "| encounters | with obstacles | vehicles | collisions | min sep [m] | not arrived "
        "| deadlock | infeasible | still moving | encounters with a vehicle not arrived "
        "| vehicle rate |",
        "|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
        f"| {s['encounters']} | {s['with_obstacles']} | {s['vehicles']} | {s['collisions']} | "
        f"{s['min_sep_m']:.2f} | {s['not_arrived']} | {s['deadlocks']} | {s['infeasible']} | "
        f"{s['still_moving']} | {s['encounters_with_deadlock']} "
        f"({100 * s['encounters_with_deadlock'] / max(1, s['encounters']):.2f} %) | "
        f"{100 * s['vehicle_not_arrived_rate']:.3f} % |",
    ])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--encounters", type=int, default=10000)
    ap.add_argument("--batch", type=int, default=100)
    ap.add_argument("--seed", type=int, default=20100601)
    ap.add_argument("--path", default="velocity", choices=("velocity", "acceleration"))
    ap.add_argument("--first-batch", type=int, default=0,
                    help="start at this batch index (resume, or split over processes)")
    ap.add_argument("--jsonl", type=Path, help="append every result row to this file")
    ap.add_argument("--summarize", type=Path, help="only summarize this JSON-lines file")
    ap.add_argument("--write", type=Path, help="update this markdown file's section")
    args = ap.parse_args()
    command = "python " + " ".join(sys.argv)
    if args.summarize:
        rows = [json.loads(line) for line in args.summarize.read_text().splitlines() if line]
        text = report(rows, args.seed, args.path, command, None)
    else:
        params = DrcaParams(maneuver="barrier")
        out = args.jsonl.open("a") if args.jsonl else None
        t0 = time.perf_counter()

        def progress(done: int, got: list[dict]) -> None:
            if out is not None:
                out.write("".join(json.dumps(r) + "\n" for r in got))
                out.flush()
            bad = sum(r["collision"] for r in got)
            lost = sum(r["not_arrived"] for r in got)
            print(f"{done:6d} encounters  {time.perf_counter() - t0:7.0f} s  batch: "
                  f"{bad} collisions, {lost} not arrived", flush=True)

        rows = run_campaign(args.seed, args.encounters, args.batch, params, path=args.path,
                            first_batch=args.first_batch, progress=progress)
        text = report(rows, args.seed, args.path, command, time.perf_counter() - t0)
    print(text)
    if args.write:
        write_section(args.write, "barrier_campaign", text)


if __name__ == "__main__":
    main()
