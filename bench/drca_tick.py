"""Time one DRCA tick, numpy and numba kernels, against ORCA's step (PyPI pyrvo) on the same states.

States: an antipodal circle with 1.5 m spacing (circumference 1.5 N), every vehicle flying at
1 m/s toward its antipode with a small seeded perturbation, N = 10, 100, 1000, 10000.
DRCA: ``gcs.core.drca.step`` (numpy, the reference) and ``gcs.kernels.drca_numba.step`` (numba,
serial), one call each: all vehicles, in-bound pairs by the neighbour search.
ORCA: ``RVOSimulator.do_step`` alone (C++, kd-tree, neighbour distance gamma, radius d_sep/2),
after the positions, velocities and preferred velocities of the same states were set.
All single-threaded, interleaved in one run; medians over repeats of the wall time, and of the
calling thread's CPU time (on a shared machine the wall time also counts time spent waiting for
a core; the CPU time does not).
Start-up: a fresh interpreter importing the numba kernel and running its warm-up, once with an
empty cache (compiles) and then with that cache (loads).

    .venv/bin/python bench/drca_tick.py [--write BENCHMARKS.md] [--sizes 10,100,1000,10000]
"""

from __future__ import annotations

import argparse
import functools
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import numba  # noqa: E402

from bench.report import write_section  # noqa: E402
from gcs.core import drca  # noqa: E402
from gcs.core.params import DrcaParams  # noqa: E402
from gcs.kernels import drca_numba  # noqa: E402

SPACING_M = 1.5
STARTUP = ("import time; t0 = time.perf_counter(); from gcs.kernels import drca_numba; "
           "drca_numba.warm_up(); print(time.perf_counter() - t0)")


def circle_states(n: int, rng: np.random.Generator) -> tuple[np.ndarray, ...]:
    radius = SPACING_M * n / (2 * np.pi)
    ang = np.linspace(0, 2 * np.pi, n, endpoint=False)
    pos = radius * np.stack([np.cos(ang), np.sin(ang)], 1)
    vel = -np.stack([np.cos(ang), np.sin(ang)], 1) + rng.normal(0, 0.05, (n, 2))
    u_d = rng.normal(0, 1.0, (n, 2))
    return pos, vel, u_d


def timed(call: Callable[[], object], repeats: int, wall: list[float], cpu: list[float],
          before: Callable[[], object] | None = None) -> None:
    for _ in range(repeats):
        if before is not None:
            before()
        c0, t0 = time.thread_time(), time.perf_counter()
        call()
        wall.append(time.perf_counter() - t0)
        cpu.append(time.thread_time() - c0)


def make_orca(pos, params):
    import pyrvo

    sim = pyrvo.RVOSimulator(params.tick_s, params.gamma_m, 32, 2.0, 2.0,
                             params.d_sep_m / 2, params.s_max_m_s)
    for p in pos:
        sim.add_agent((float(p[0]), float(p[1])))
    return sim


def orca_setter(sim, pos, vel) -> Callable[[], None]:
    def set_states() -> None:
        for k, (p, v) in enumerate(zip(pos.tolist(), vel.tolist(), strict=True)):
            sim.set_agent_position(k, tuple(p))
            sim.set_agent_velocity(k, tuple(v))
            sim.set_agent_pref_velocity(k, tuple(v))
    return set_states


def startup_s(cache_dir: str, script: str = STARTUP) -> float:
    """Seconds a fresh interpreter takes to run ``script`` (which prints them) with this numba
    cache."""
    env = {**os.environ, "NUMBA_CACHE_DIR": cache_dir, "PYTHONPATH": str(ROOT)}
    out = subprocess.run([sys.executable, "-c", script], env=env, check=True,
                         capture_output=True, text=True)
    return float(out.stdout.strip())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="10,100,1000,10000")
    ap.add_argument("--write", type=Path, help="update this markdown file's drca_tick section")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as cache:
        cold_s = startup_s(cache)
        warm_s = statistics.median(startup_s(cache) for _ in range(3))
    print(f"numba kernel start-up: cold (empty cache) {cold_s:.2f} s, warm {warm_s:.2f} s")
    params = DrcaParams()
    rng = np.random.default_rng(1)
    drca_numba.warm_up()
    rows = []
    for n in [int(s) for s in args.sizes.split(",")]:
        repeats = max(15, min(300, 30000 // n))
        pos, vel, u_d = circle_states(n, rng)
        sim = make_orca(pos, params)
        calls = {"numpy": functools.partial(drca.step, pos, vel, u_d, params),
                 "numba": functools.partial(drca_numba.step, pos, vel, u_d, params),
                 "orca": sim.do_step}
        ref, out = calls["numpy"](), calls["numba"]()
        assert np.allclose(out.u_ne_m_s2, ref.u_ne_m_s2, rtol=0, atol=1e-9)  # same tick
        wall: dict[str, list[float]] = {k: [] for k in calls}
        cpu: dict[str, list[float]] = {k: [] for k in calls}
        for _ in range(3):                 # interleave the three, side by side
            for name, call in calls.items():
                timed(call, repeats // 3 + 1, wall[name], cpu[name],
                      orca_setter(sim, pos, vel) if name == "orca" else None)
        med = {k: statistics.median(v) * 1e3 for k, v in wall.items()}
        cpu_med = {k: statistics.median(v) * 1e3 for k, v in cpu.items()}
        rows.append((n, ref.n_pairs, med, cpu_med))
        print(f"N={n:6d} pairs={ref.n_pairs:7d} numpy {med['numpy']:8.3f} ms  "
              f"numba {med['numba']:8.3f} ms  orca {med['orca']:8.3f} ms  "
              f"(cpu {cpu_med['numba']:.3f} / {cpu_med['orca']:.3f} ms)")
    report = _report(rows, cold_s, warm_s)
    print(report)
    if args.write:
        write_section(args.write, "drca_tick", report)


def _report(rows, cold_s: float, warm_s: float) -> str:
    load = ", ".join(f"{x:.1f}" for x in os.getloadavg())
    lines = [
        "## DRCA tick vs ORCA step (`bench/drca_tick.py`)",
        "",
        "Command: `.venv/bin/python bench/drca_tick.py --write BENCHMARKS.md` "
        f"(Python {platform.python_version()}, numpy {np.__version__}, numba {numba.__version__};"
        f" {os.cpu_count()} cores, load average {load} at the end).",
        "Antipodal circle, 1.5 m spacing, in-bound pairs within gamma = 6 m. Wall-time medians; "
        "CPU = the calling thread's CPU time (the same calls; the machine is shared). All "
        "single-threaded. Targets (issue 14): numba DRCA <= ORCA at N = 1000 and 10000, "
        "<= 0.1 ms at N = 10, <= 20 ms at N = 10000.",
        f"numba kernel start-up in a fresh interpreter (import, load, warm-up tick): "
        f"**{warm_s:.2f} s** with its cache, {cold_s:.1f} s the first time "
        "(empty cache: compiles).",
        "",
        "| N | directed in-bound pairs | numpy DRCA [ms] | numba DRCA [ms] | ORCA do_step [ms] "
        "| numba / ORCA | numba / numpy | numba CPU [ms] | ORCA CPU [ms] | numba / ORCA, CPU |",
        "|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for n, pairs, med, cpu in rows:
        lines.append(
            f"| {n} | {pairs} | {med['numpy']:.3f} | {med['numba']:.3f} | {med['orca']:.3f} | "
            f"{med['numba'] / med['orca']:.2f} | {med['numba'] / med['numpy']:.3f} | "
            f"{cpu['numba']:.3f} | {cpu['orca']:.3f} | {cpu['numba'] / cpu['orca']:.2f} |")
    return "\n".join(lines)


if __name__ == "__main__":
    main()
