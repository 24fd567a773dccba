"""Time one DRCA tick against ORCA's step (PyPI pyrvo) on the same states.

States: an antipodal circle with 1.5 m spacing (circumference 1.5 N), every vehicle flying at
1 m/s toward its antipode with a small seeded perturbation, N = 10, 100, 1000, 10000.
DRCA: ``gcs.core.drca.step`` (one call: all vehicles, in-bound pairs by the neighbour grid).
ORCA: ``RVOSimulator.do_step`` alone (C++, kd-tree, neighbour distance gamma, radius d_sep/2),
after the positions, velocities and preferred velocities of the same states were set.
Both single-threaded, interleaved in one run; medians over repeats.

    .venv/bin/python bench/drca_tick.py [--write BENCHMARKS.md] [--sizes 10,100,1000,10000]
    .venv/bin/python bench/drca_tick.py --maneuvers [--write BENCHMARKS.md] [--sizes 100,1000]

``--maneuvers`` times the two DRCA maneuvers instead (all_turn_left and barrier, interleaved on
the same states, section ``drca_tick_maneuvers``): the barrier's budget is 1.5x all_turn_left at
N = 1000 (issue 12).
"""

from __future__ import annotations

import argparse
import platform
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from bench.report import write_section
from gcs.core import drca
from gcs.core.params import DrcaParams

SPACING_M = 1.5


def circle_states(n: int, rng: np.random.Generator) -> tuple[np.ndarray, ...]:
    radius = SPACING_M * n / (2 * np.pi)
    ang = np.linspace(0, 2 * np.pi, n, endpoint=False)
    pos = radius * np.stack([np.cos(ang), np.sin(ang)], 1)
    vel = -np.stack([np.cos(ang), np.sin(ang)], 1) + rng.normal(0, 0.05, (n, 2))
    u_d = rng.normal(0, 1.0, (n, 2))
    return pos, vel, u_d


def time_drca(pos, vel, u_d, params, repeats: int) -> list[float]:
    out = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        drca.step(pos, vel, u_d, params)
        out.append(time.perf_counter() - t0)
    return out


def compare_maneuvers(sizes: list[int], write: Path | None) -> None:
    """all_turn_left vs barrier on the same states, interleaved; medians and their ratio."""
    atl, bar = DrcaParams(), DrcaParams(maneuver="barrier")
    rng = np.random.default_rng(1)
    lines = [
        "## DRCA tick: all_turn_left vs barrier maneuver (`bench/drca_tick.py --maneuvers`)",
        "",
        f"Python {platform.python_version()}, numpy {np.__version__}; the states of the section "
        "above; the two maneuvers interleaved in one run, medians. Budget: barrier <= 1.5x "
        "all_turn_left at N = 1000.",
        "",
        "| N | all_turn_left median [ms] | barrier median [ms] | barrier / all_turn_left |",
        "|---:|---:|---:|---:|",
    ]
    for n in sizes:
        repeats = max(15, min(300, 30000 // n))
        pos, vel, u_d = circle_states(n, rng)
        drca.step(pos, vel, u_d, atl)
        drca.step(pos, vel, u_d, bar)
        a_times: list[float] = []
        b_times: list[float] = []
        for _ in range(5):
            a_times += time_drca(pos, vel, u_d, atl, repeats // 5 + 1)
            b_times += time_drca(pos, vel, u_d, bar, repeats // 5 + 1)
        a_med, b_med = statistics.median(a_times), statistics.median(b_times)
        print(f"N={n:6d} all_turn_left {a_med * 1e3:8.3f} ms  barrier {b_med * 1e3:8.3f} ms  "
              f"ratio {b_med / a_med:.2f}")
        lines.append(f"| {n} | {a_med * 1e3:.3f} | {b_med * 1e3:.3f} | {b_med / a_med:.2f} |")
    report = "\n".join(lines)
    print(report)
    if write:
        write_section(write, "drca_tick_maneuvers", report)


def make_orca(pos, vel, params):
    import pyrvo

    sim = pyrvo.RVOSimulator(params.tick_s, params.gamma_m, 32, 2.0, 2.0,
                             params.d_sep_m / 2, params.s_max_m_s)
    for p in pos:
        sim.add_agent((float(p[0]), float(p[1])))
    return sim


def time_orca(sim, pos, vel, repeats: int) -> list[float]:
    out = []
    for _ in range(repeats):
        for k, (p, v) in enumerate(zip(pos.tolist(), vel.tolist(), strict=True)):
            sim.set_agent_position(k, tuple(p))
            sim.set_agent_velocity(k, tuple(v))
            sim.set_agent_pref_velocity(k, tuple(v))
        t0 = time.perf_counter()
        sim.do_step()
        out.append(time.perf_counter() - t0)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="10,100,1000,10000")
    ap.add_argument("--write", type=Path, help="update this markdown file's drca_tick section")
    ap.add_argument("--maneuvers", action="store_true",
                    help="time all_turn_left against barrier instead of DRCA against ORCA")
    args = ap.parse_args()
    if args.maneuvers:
        compare_maneuvers([int(s) for s in args.sizes.split(",")], args.write)
        return
    params = DrcaParams()
    rng = np.random.default_rng(1)
    rows = []
    for n in [int(s) for s in args.sizes.split(",")]:
        repeats = max(15, min(300, 30000 // n))
        pos, vel, u_d = circle_states(n, rng)
        sim = make_orca(pos, vel, params)
        drca.step(pos, vel, u_d, params)  # warm-up
        d_times, o_times = [], []
        for _ in range(3):                 # interleave the two, side by side
            d_times += time_drca(pos, vel, u_d, params, repeats // 3 + 1)
            o_times += time_orca(sim, pos, vel, repeats // 3 + 1)
        pairs = drca.step(pos, vel, u_d, params).n_pairs
        d_med, o_med = statistics.median(d_times), statistics.median(o_times)
        rows.append((n, pairs, d_med, o_med))
        print(f"N={n:6d} pairs={pairs:7d} drca {d_med * 1e3:8.3f} ms  orca {o_med * 1e3:8.3f} ms")
    base = {n: d for n, _, d, _ in rows}
    lines = [
        "## DRCA tick vs ORCA step (`bench/drca_tick.py`)",
        "",
        "Command: `.venv/bin/python bench/drca_tick.py --write BENCHMARKS.md` "
        f"(Python {platform.python_version()}, numpy {np.__version__}).",
        "Antipodal circle, 1.5 m spacing, in-bound pairs within gamma = 6 m. "
        "Target: 1000 vehicles < 5 ms; 10000 within 15x of 1000.",
        "",
        "| N | directed in-bound pairs | DRCA median [ms] | ORCA do_step median [ms] "
        "| DRCA / ORCA | DRCA cost / DRCA(N=1000) |",
        "|---:|---:|---:|---:|---:|---:|",
    ]
    for n, pairs, d_med, o_med in rows:
        rel = f"{d_med / base[1000]:.2f}" if 1000 in base else "-"
        lines.append(f"| {n} | {pairs} | {d_med * 1e3:.3f} | {o_med * 1e3:.3f} | "
                     f"{d_med / o_med:.2f} | {rel} |")
    report = "\n".join(lines)
    print(report)
    if args.write:
        write_section(args.write, "drca_tick", report)


if __name__ == "__main__":
    main()
