"""DRCA tick cost: the thesis's all_turn_left against the barrier maneuver, side by side.

Same states as bench/drca_tick.py (vehicles on a circle flying inward), the two maneuvers
interleaved in one run on the numpy reference, medians and their ratio (issue budget: barrier
<= 1.5x all_turn_left at N = 1000).

    .venv/bin/python bench/maneuver_tick.py [--sizes 100,1000] [--write BENCHMARKS.md]
"""

from __future__ import annotations

import platform
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from bench.drca_tick import circle_states
from bench.report import publish, sizes_and_write
from gcs.core import drca
from gcs.core.params import DrcaParams


def time_drca(pos, vel, u_d, params, repeats: int) -> list[tuple[float, float]]:
    """(wall, calling thread's CPU) time of each of ``repeats`` ticks [s]."""
    times = []
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.thread_time()
        drca.step(pos, vel, u_d, params)
        times.append((time.perf_counter() - t0, time.thread_time() - c0))
    return times


def compare_maneuvers(sizes: list[int], write: Path | None) -> None:
    """all_turn_left vs barrier on the same states, interleaved; medians and their ratio."""
    atl, bar = DrcaParams(), DrcaParams(maneuver="barrier")
    rng = np.random.default_rng(1)
    lines = [
        "## DRCA tick: all_turn_left vs barrier maneuver (`bench/maneuver_tick.py`)",
        "",
        f"Python {platform.python_version()}, numpy {np.__version__}; the states of "
        "bench/drca_tick.py; the two maneuvers interleaved in one run, medians. Budget: barrier "
        "<= 1.5x all_turn_left at N = 1000. CPU: the calling thread's CPU time of the same calls "
        "(steadier than wall time on a loaded machine).",
        f"Command: `.venv/bin/python bench/maneuver_tick.py {' '.join(sys.argv[1:])}`.",
        "",
        "| N | all_turn_left median [ms] | barrier median [ms] | barrier / all_turn_left "
        "| all_turn_left CPU [ms] | barrier CPU [ms] | barrier / all_turn_left, CPU |",
        "|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for n in sizes:
        repeats = max(15, min(300, 30000 // n))
        pos, vel, u_d = circle_states(n, rng)
        drca.step(pos, vel, u_d, atl)
        drca.step(pos, vel, u_d, bar)
        a_times: list[tuple[float, float]] = []
        b_times: list[tuple[float, float]] = []
        for _ in range(5):
            a_times += time_drca(pos, vel, u_d, atl, repeats // 5 + 1)
            b_times += time_drca(pos, vel, u_d, bar, repeats // 5 + 1)
        a_med, b_med = (statistics.median(t[0] for t in x) for x in (a_times, b_times))
        a_cpu, b_cpu = (statistics.median(t[1] for t in x) for x in (a_times, b_times))
        lines.append(f"| {n} | {a_med * 1e3:.3f} | {b_med * 1e3:.3f} | {b_med / a_med:.2f} "
                     f"| {a_cpu * 1e3:.3f} | {b_cpu * 1e3:.3f} | {b_cpu / a_cpu:.2f} |")
    publish("\n".join(lines), write, "drca_tick_maneuvers")


def main() -> None:
    compare_maneuvers(*sizes_and_write(__doc__, "10,100,1000,10000"))


if __name__ == "__main__":
    main()
