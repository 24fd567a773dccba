"""The daemon's barrier tick with and without the approach rate, side by side.

gcs.settings.DAEMON_DRCA (PX4's measured response, barrier_approach_s = 1 s) against the same
with barrier_approach_s = 0, on two kinds of states: bench/drca_tick.py's circle (vehicles on a
circle flying inward) and a 3 m grid with random velocities (a lab's hover grid, as in
bench/loop_latency.py). Interleaved in one run, medians and their ratio.

    .venv/bin/python bench/barrier_approach.py [--sizes 10,100,1000] [--write BENCHMARKS.md]
"""

from __future__ import annotations

import platform
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from bench.drca_tick import circle_states
from bench.report import publish, sizes_and_write
from gcs.core import drca
from gcs.core.params import DrcaParams
from gcs.settings import DAEMON_DRCA

GRID_SPACING_M = 3.0


def grid_states(n: int, rng: np.random.Generator) -> tuple[np.ndarray, ...]:
    """n vehicles on a square grid GRID_SPACING_M apart, velocities ~ N(0, 0.3 m/s)."""
    side = int(np.ceil(np.sqrt(n)))
    cells = np.stack(np.meshgrid(np.arange(side), np.arange(side)), -1).reshape(-1, 2)[:n]
    return (GRID_SPACING_M * cells.astype(float), rng.normal(0, 0.3, (n, 2)),
            rng.normal(0, 1.0, (n, 2)))


STATES: dict[str, Callable[[int, np.random.Generator], tuple[np.ndarray, ...]]] = {
    "circle": circle_states, "grid 3 m": grid_states}


def compare(sizes: list[int], write: Path | None) -> None:
    with_rate = DrcaParams(**DAEMON_DRCA)
    without = DrcaParams(**{**DAEMON_DRCA, "barrier_approach_s": 0.0})
    rng = np.random.default_rng(1)
    lines = [
        "## Barrier approach rate: the daemon's tick (`bench/barrier_approach.py`)",
        "",
        f"Python {platform.python_version()}, numpy {np.__version__}; numpy reference; "
        "gcs.settings.DAEMON_DRCA (barrier_approach_s = 1 s) against the same with 0, "
        "interleaved in one run, medians of wall time.",
        f"Command: `.venv/bin/python bench/barrier_approach.py {' '.join(sys.argv[1:])}`.",
        "",
        "| states | N | without [ms] | with [ms] | with / without |",
        "|---|---:|---:|---:|---:|",
    ]
    for name, make in STATES.items():
        for n in sizes:
            pos, vel, u_d = make(n, rng)
            times: dict[str, list[float]] = {"without": [], "with": []}
            for _ in range(max(10, min(200, 20000 // n))):
                for key, params in (("without", without), ("with", with_rate)):
                    t0 = time.perf_counter()
                    drca.step(pos, vel, u_d, params)
                    times[key].append(time.perf_counter() - t0)
            a, b = (statistics.median(times[k]) for k in ("without", "with"))
            lines.append(f"| {name} | {n} | {a * 1e3:.3f} | {b * 1e3:.3f} | {b / a:.2f} |")
    publish("\n".join(lines), write, "barrier_approach")


def main() -> None:
    compare(*sizes_and_write(__doc__, "10,100,1000"))


if __name__ == "__main__":
    main()
