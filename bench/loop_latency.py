"""Daemon loop latency and jitter for 4, 25 and 100 vehicles, against sitl-mock over loopback.

For each N: a generated mission (vehicles on a 3 m grid, so each has neighbours within gamma;
takeoff, hover, land) is flown by the real daemon in this process, sitl-mock in a child process.
The daemon records per tick: its deadline, start, the moment its last setpoint datagram left,
and the arrival of the newest mocap datagram. Reported, median and p99:
* jitter: tick start - deadline;
* tick: tick start -> last setpoint sent (snapshot, mission, DRCA, command path, N sendto);
* mocap -> setpoint: newest mocap datagram's arrival -> last setpoint sent (on clock ticks this
  includes waiting for the next 50 Hz deadline, up to one period; on mocap ticks the tick starts
  on the frame, ``gcs.tick_source``);
and the daemon's CPU (this process's CPU time over wall time; sitl-mock is not counted). The
shared host's load is not visible from inside this VM, so each run is bracketed by a probe of
it: the median of 100 bare loopback sends (bench/setpoint_send.py's syscalls path, 5 s).

    .venv/bin/python bench/loop_latency.py [--sizes 4,25,100] [--hover-s 8]
        [--realtime-priority 10] [--tick-sources mocap,clock] [--kernel numba]
        [--drca thesis,daemon] [--cpu-latency-us none,0] [--write BENCHMARKS.md]
        [--section loop_latency_10min]

``--drca``: "thesis" flies the thesis's DRCA (all_turn_left), "daemon" what a config without a
maneuver flies (gcs.settings.DAEMON_DRCA: the barrier); both on ``--kernel``.
``--cpu-latency-us``: ``gcs.cpu_latency_us`` values ("none": no request; 0: idle CPUs poll).
"""

from __future__ import annotations

import argparse
import asyncio
import itertools
import math
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from bench.report import stop_children_on_sigterm, write_section
from bench.setpoint_send import host_probe_ms
from gcs.mission import load_mission
from gcs.settings import DAEMON_DRCA, ZenohSettings
from gcs.sim.networked import run_networked


def grid_mission(n: int, spacing_m: float, hover_s: float) -> str:
    side = math.ceil(math.sqrt(n))
    lines = [f"vehicle {i + 1}, start => ({(i // side) * spacing_m}, {(i % side) * spacing_m});"
             for i in range(n)]
    lines += [f"for my $v (1..{n}) {{ takeoff $v, alt => 1.0; }}", "barrier;",
              f"for my $v (1..{n}) {{ hover $v, {hover_s}; }}", "barrier;",
              f"for my $v (1..{n}) {{ land $v; }}"]
    return "\n".join(lines) + "\n"


async def measure(n: int, hover_s: float, tmp: Path, realtime_priority: int = 0,
                  tick_source: str = "mocap", kernel: str = "numba",
                  drca: str = "thesis", cpu_latency_us: int | None = None) -> dict:
    path = tmp / f"grid{n}.mission"
    path.write_text(grid_mission(n, 3.0, hover_s))
    mission = load_mission(path)
    loops, first_tick_frames = [], []

    def on_loop(loop) -> None:          # counts the mocap frames from the first tick on
        loops.append(loop)
        tick = loop.tick

        def counted(t_s: float) -> None:
            if not first_tick_frames:
                first_tick_frames.append(loop.tracker.stats.frames)
            tick(t_s)
        loop.tick = counted

    wall0, cpu0 = time.perf_counter(), time.process_time()
    summary = await run_networked(mission, log_path=tmp / f"grid{n}.mcap",
                                  overrides={**(DAEMON_DRCA if drca == "daemon" else {}),
                                             "kernel": kernel},
                                  realtime_priority=realtime_priority, tick_source=tick_source,
                                  cpu_latency_us=cpu_latency_us,
                                  zenoh=ZenohSettings(enabled=False),   # the loop alone
                                  on_loop=on_loop)
    summary["daemon_cpu_share"] = (time.process_time() - cpu0) / (time.perf_counter() - wall0)
    frames = loops[0].tracker.stats.frames - first_tick_frames[0]
    summary["mocap_hz"] = frames / max(summary["duration_s"], 1e-9)
    return summary


def main() -> None:
    stop_children_on_sigterm()
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="4,25,100")
    ap.add_argument("--hover-s", type=float, default=8.0)
    ap.add_argument("--realtime-priority", type=int, default=10,
                    help="SCHED_FIFO priority of the second run per size (0: skip it)")
    ap.add_argument("--tick-sources", default="mocap,clock",
                    help="gcs.tick_source values, each size and scheduler flown with each")
    ap.add_argument("--kernel", default="numba", choices=("numba", "numpy"),
                    help="the DRCA kernel (config/lab.toml's: numba)")
    ap.add_argument("--drca", default="thesis",
                    help="thesis (all_turn_left) and/or daemon (DAEMON_DRCA), both on --kernel, "
                         "comma-separated, each flown side by side")
    ap.add_argument("--cpu-latency-us", default="none",
                    help="gcs.cpu_latency_us values, comma-separated (none: no request), each "
                         "size and scheduler flown with each")
    ap.add_argument("--write", type=Path)
    ap.add_argument("--section", default="loop_latency",
                    help="the BENCHMARKS.md section to write (a long run keeps its own)")
    args = ap.parse_args()
    rows = []
    latencies = [None if v == "none" else int(v) for v in args.cpu_latency_us.split(",")]
    schedulers = [("default", 0)] + ([(f"SCHED_FIFO {args.realtime_priority}",
                                       args.realtime_priority)] if args.realtime_priority else [])
    with tempfile.TemporaryDirectory() as tmp:
        for n in [int(s) for s in args.sizes.split(",")]:
            for label, prio in schedulers:       # side by side in one run
                for source, drca, qos in itertools.product(args.tick_sources.split(","),
                                                           args.drca.split(","), latencies):
                    before_ms = host_probe_ms()
                    s = asyncio.run(measure(n, args.hover_s, Path(tmp), prio, source,
                                            args.kernel, drca, qos))
                    s["host_probe_ms"] = (before_ms, host_probe_ms())
                    rows.append((n, drca, label, qos, source, s))
                    print(n, drca, label, qos, source, {k: s.get(k) for k in (
                        "completed", "ticks", "overruns", "tick_p50_ms", "tick_p99_ms",
                        "prepare_p50_ms",
                        "mocap_to_setpoint_p99_ms", "daemon_cpu_share", "host_probe_ms")})
    section = "" if args.section == "loop_latency" else f" --section {args.section}"
    qos_arg = ("" if args.cpu_latency_us == "none"
               else f" --cpu-latency-us {args.cpu_latency_us}")
    lines = [
        f"## Daemon loop latency (`bench/loop_latency.py{section}`)",
        "",
        f"Command: `.venv/bin/python bench/loop_latency.py --sizes {args.sizes} "
        f"--hover-s {args.hover_s:g} --realtime-priority {args.realtime_priority} "
        f"--tick-sources {args.tick_sources} --kernel {args.kernel} --drca {args.drca}"
        f"{qos_arg} --write BENCHMARKS.md"
        f"{section}`. "
        "The daemon and sitl-mock "
        "share the 2 cores. Target at 100 vehicles (issue 14): mocap -> setpoint p99 <= 3 ms, "
        "tick p50 <= 1 ms, no overruns at 50 Hz. Each size runs on the default scheduler, "
        "then with `gcs.realtime_priority` (SCHED_FIFO for the daemon's thread); each with "
        "ticks started by the mocap frame and by the clock (`gcs.tick_source`); CPU latency: "
        "`gcs.cpu_latency_us` (- none; 0: idle CPUs poll).",
        "",
        "| N | DRCA | scheduler | CPU latency [us] | tick source | ticks | overruns "
        "| jitter p50 / p99 [ms] "
        "| tick p50 / p99 [ms] | mocap -> setpoint p50 / p99 [ms] "
        "| before the frame p50 / p99 [ms] | daemon CPU [% of a core] "
        "| mocap frames received [Hz] | completed | true min separation [m] "
        "| host: 100 bare sends before / after [ms] |",
        "|---:|---|---|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|---|---:|---:|",
    ]
    for n, drca, label, qos, source, s in rows:
        lines.append(
            f"| {n} | {drca} | {label} | {'-' if qos is None else qos} | {source} | "
            f"{s['ticks']} | {s['overruns']} | "
            f"{s['jitter_p50_ms']} / {s['jitter_p99_ms']} | "
            f"{s['tick_p50_ms']} / {s['tick_p99_ms']} | "
            f"{s['mocap_to_setpoint_p50_ms']} / {s['mocap_to_setpoint_p99_ms']} | "
            f"{s['prepare_p50_ms'] or '-'} / {s['prepare_p99_ms'] or '-'} | "
            f"{100 * s['daemon_cpu_share']:.0f} | {s['mocap_hz']:.0f} | "
            f"{'yes' if s['completed'] else 'no'} | {_metres(s.get('true_min_separation_m'))} | "
            f"{s['host_probe_ms'][0]:.2f} / {s['host_probe_ms'][1]:.2f} |")
    lines += ["", "tick = tick start to the last setpoint datagram sent; before the frame: "
              "on mocap ticks, the part of the tick no frame changes (the telemetry taken, the "
              "links and autopilots watched: `ControlLoop.prepare`), run when the tick's window "
              "opens and not in the tick's span; on clock ticks mocap "
              "-> setpoint includes the wait for the next 50 Hz deadline (mocap runs at 100 Hz); "
              "on mocap ticks jitter (start - slot) is negative by up to half a period; mocap "
              "frames "
              "received: what reached the daemon from sitl-mock's 100 Hz emulator, from the "
              "first tick to the last; completed and true min separation: the flight itself (the "
              "mission done, every pair's minimum over sitl-mock's true states); host: the "
              "median of 100 bare `send` calls on loopback just before and after the run "
              "(bench/setpoint_send.py's syscalls path), how busy the shared host was: "
              "0.33-0.40 ms in its quiet hours, 0.6-1.0 ms in its busy ones."]
    report = "\n".join(lines)
    print(report)
    if args.write:
        write_section(args.write, args.section, report)


def _metres(value: float | None) -> str:
    return "-" if value is None else f"{value:.2f}"


if __name__ == "__main__":
    main()
