"""Issue 12's acceptance sets flown with the barrier maneuver on two vehicle models, both paths.

Models: the default quadrotor (drca_common.dynamics.QuadParams: velocity loop 0.25 s, attitude
lag 0.08 s) and an ideal one (attitude lag 1 ms: on the acceleration path it is the double
integrator of the certificate, limited to u_max; on the velocity path a first-order velocity
loop). Lockstep, 50 Hz, thesis Table 6.1 parameters, maneuver barrier.

    .venv/bin/python bench/barrier_acceptance.py [--write BENCHMARKS.md]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from bench.report import write_section
from drca_common.dynamics import QuadParams
from gcs.sim.lockstep import SimOptions
from gcs.studies import compare, encounters

SETS = ("circle_50", "circle_100", "circle_spaced_50", "random_50", "flows_2x9", "obstacles_flow")
MODELS = {"quadrotor": QuadParams(), "ideal": QuadParams(tau_tilt_s=0.001)}
METHODS = ("drca_barrier", "drca_barrier_acc")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sets", default=",".join(SETS))
    ap.add_argument("--write", type=Path, help="update this markdown file's section")
    args = ap.parse_args()
    lines = [
        "## Barrier maneuver: acceptance sets on two vehicle models "
        "(`bench/barrier_acceptance.py`)",
        "",
        "Lockstep, 50 Hz, thesis Table 6.1 parameters, seed 20100601. quadrotor: the default "
        "model; ideal: attitude lag 1 ms (the double integrator on the acceleration path). "
        "Command: `.venv/bin/python bench/barrier_acceptance.py`.",
        "",
        "| encounter | model | method | N | collisions | min sep [m] | arrived 2x | arrived 6x "
        "| deadlocks | time / T | max speed [m/s] |",
        "|---|---|---|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    t0 = time.perf_counter()
    for enc in encounters.select(args.sets.split(",")):
        for model, quad in MODELS.items():
            for method in METHODS:
                r = compare.fly(enc, method, options=SimOptions(quad=quad)).row
                line = (f"| {enc.name} | {model} | {method} | {r['vehicles']} | "
                        f"{r['collisions']} | {r['min_separation_m']:.2f} | "
                        f"{r['arrived_2x']:.2f} | {r['arrived_6x']:.2f} | {r['deadlocks']} | "
                        f"{r['time_ratio']:.2f} | {r['max_speed_m_s']:.3f} |")
                print(line, flush=True)
                lines.append(line)
    lines.insert(3, f"Wall time {time.perf_counter() - t0:.0f} s.")
    report = "\n".join(lines)
    print(report)
    if args.write:
        write_section(args.write, "barrier_acceptance", report)


if __name__ == "__main__":
    main()
