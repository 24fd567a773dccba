"""The daemon's default DRCA (the barrier, gcs.settings.DAEMON_DRCA) on numpy and compiled, beside
the compiled thesis DRCA and ORCA's step (PyPI pyrvo), on the same states.

States: bench/drca_tick.py's antipodal circle (1.5 m spacing, every vehicle flying inward) and
bench/barrier_approach.py's 3 m hover grid with random velocities, N = 10, 100, 1000, 10000.
The barrier is called as the command path calls it (desired velocity = u_d gain + v, gain
DAEMON_DRCA's vel_tau_s). All single-threaded, interleaved in one run, medians of wall time.
Start-up: a fresh interpreter importing the barrier kernel and running its warm-up, with an
empty cache (compiles) and then with that cache.

    .venv/bin/python bench/barrier_kernel.py [--sizes 10,100,1000,10000] [--write BENCHMARKS.md]
"""

from __future__ import annotations

import functools
import platform
import statistics
import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from bench.barrier_approach import STATES
from bench.drca_tick import make_orca, orca_setter, startup_s, timed
from bench.report import publish, sizes_and_write
from gcs.core import drca
from gcs.core.params import DrcaParams
from gcs.kernels import barrier_numba, drca_numba
from gcs.settings import DAEMON_DRCA

STARTUP = ("import time; t0 = time.perf_counter(); from gcs.kernels import barrier_numba; "
           "barrier_numba.warm_up(); print(time.perf_counter() - t0)")
#: Above this N the numpy barrier is timed fewer times (one call takes a large part of a second).
SLOW_N = 5000


def measure(sizes: list[int]) -> tuple[list[tuple], float, float]:
    with tempfile.TemporaryDirectory() as cache:
        cold_s = startup_s(cache, STARTUP)
        warm_s = statistics.median(startup_s(cache, STARTUP) for _ in range(3))
    barrier = DrcaParams(**DAEMON_DRCA)
    thesis = DrcaParams()
    gain_s = barrier.vel_tau_s
    barrier_numba.warm_up()
    drca_numba.warm_up()
    rng = np.random.default_rng(1)
    rows = []
    for state, make in STATES.items():
        for n in sizes:
            pos, vel, u_d = make(n, rng)
            kw = {"vel_des_ne_m_s": vel + u_d * gain_s, "gain_s": gain_s}
            sim = make_orca(pos, thesis)
            calls = {"numpy": functools.partial(drca.step, pos, vel, u_d, barrier, **kw),
                     "numba": functools.partial(barrier_numba.step, pos, vel, u_d, barrier, **kw),
                     "thesis": functools.partial(drca_numba.step, pos, vel, u_d, thesis),
                     "orca": sim.do_step}
            ref, out = calls["numpy"](), calls["numba"]()
            np.testing.assert_allclose(out.u_ne_m_s2, ref.u_ne_m_s2, rtol=0, atol=1e-9)
            wall: dict[str, list[float]] = {k: [] for k in calls}
            repeats = max(15, min(300, 30000 // n))
            for _ in range(3):                 # interleaved, side by side
                for name, call in calls.items():
                    count = 2 if name == "numpy" and n > SLOW_N else repeats // 3 + 1
                    timed(call, count, wall[name], [],
                          orca_setter(sim, pos, vel) if name == "orca" else None)
            med = {k: statistics.median(v) * 1e3 for k, v in wall.items()}
            rows.append((state, n, ref.n_pairs, int((ref.mode == drca.MODE_MANEUVER).sum()),
                         med))
            print(state, n, {k: round(v, 3) for k, v in med.items()})
    return rows, cold_s, warm_s


def report(rows: list[tuple], cold_s: float, warm_s: float, argv: list[str]) -> str:
    lines = [
        "## The default DRCA compiled: barrier kernel (`bench/barrier_kernel.py`)",
        "",
        f"Command: `.venv/bin/python bench/barrier_kernel.py {' '.join(argv)}` (Python "
        f"{platform.python_version()}, numpy {np.__version__}). gcs.settings.DAEMON_DRCA (the "
        "barrier with the approach rate) on the numpy reference and on gcs/kernels/"
        "barrier_numba.py, the compiled thesis DRCA (DrcaParams()) and ORCA's do_step on the "
        "same states; single-threaded, interleaved, medians of wall time.",
        f"Barrier kernel start-up in a fresh interpreter (import, load, warm-up tick): "
        f"**{warm_s:.2f} s** with its cache, {cold_s:.1f} s the first time (empty cache).",
        "",
        "| states | N | directed in-bound pairs | filtered vehicles | numpy barrier [ms] | "
        "numba barrier [ms] | numba / numpy | numba thesis [ms] | ORCA do_step [ms] | "
        "barrier / ORCA |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for state, n, pairs, filtered, m in rows:
        lines.append(
            f"| {state} | {n} | {pairs} | {filtered} | {m['numpy']:.3f} | {m['numba']:.3f} | "
            f"{m['numba'] / m['numpy']:.3f} | {m['thesis']:.3f} | {m['orca']:.3f} | "
            f"{m['numba'] / m['orca']:.2f} |")
    return "\n".join(lines)


def main() -> None:
    sizes, write = sizes_and_write(__doc__, "10,100,1000,10000")
    rows, cold_s, warm_s = measure(sizes)
    publish(report(rows, cold_s, warm_s, sys.argv[1:]), write, "barrier_kernel")


if __name__ == "__main__":
    main()
