"""Soak: `drca-gcs serve` beside sitl-mock for hours of simulated time, a mission every minute.

Both run on one scaled clock (`sitl-mock --speedup X`, `drca-gcs serve --speedup X`: the
service's event loop runs X times faster, gcs.clock.ScaledTimeLoop), so two simulated hours take
12 minutes of wall time at X = 10. Every simulated minute a new `drca-gcs fly` process submits a
one-vehicle mission (take off, 2 m out and back, land; the vehicles take turns). The service's
RSS is sampled from /proc; its loop statistics come from `drca-gcs status`. Outside `make bench`'s
default run (12 min):

    .venv/bin/python bench/soak.py [--vehicles 20] [--speedup 10] [--sim-hours 2]
        [--write BENCHMARKS.md]
"""

from __future__ import annotations

import argparse
import asyncio
import collections
import contextlib
import json
import re
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

if __package__ in (None, ""):
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench.report import stop_children_on_sigterm, write_section
from gcs.io.ports import free_tcp_port, free_udp_port
from gcs.sim.networked import SIM_HOME, sitl_mock

GRID_SPACING_M = 4.0
WARMUP_SIM_S = 600.0
"""RSS growth is judged after this much simulated time (the vehicles are connected, the first
flight-log file has rotated)."""


def _start_ne_m(k: int) -> tuple[float, float]:
    return (GRID_SPACING_M * (k // 5), GRID_SPACING_M * (k % 5))


def _fleet_mission(n: int) -> str:
    return "".join(f"vehicle {k + 1}, start => ({n_m:g}, {e_m:g});\n"
                   for k in range(n) for n_m, e_m in [_start_ne_m(k)])


def _hop(sys_id: int) -> str:
    n_m, e_m = _start_ne_m(sys_id - 1)
    return (f"vehicle {sys_id}, start => ({n_m:g}, {e_m:g});\ntakeoff {sys_id}, alt => 1;\n"
            f"goto {sys_id}, ({n_m + 2:g}, {e_m:g}), speed => 1;\narrive {sys_id}, timeout => 30;\n"
            f"goto {sys_id}, ({n_m:g}, {e_m:g}), speed => 1;\narrive {sys_id}, timeout => 30;\n"
            f"land {sys_id};\n")


def _rss_mb(pid: int) -> float:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    raise RuntimeError(f"no VmRSS for pid {pid}")


def _status(config: Path) -> dict[str, Any] | None:
    out = subprocess.run([sys.executable, "-m", "gcs", "status", "--config", str(config),
                          "--timeout-s", "5"], capture_output=True, text=True, check=False)
    return json.loads(out.stdout) if out.returncode == 0 else None


async def soak(n: int, speedup: float, sim_hours: float, mission_every_sim_s: float
               ) -> dict[str, Any]:
    work = Path(tempfile.mkdtemp(prefix="soak_"))
    fleet = work / "fleet.mission"
    fleet.write_text(_fleet_mission(n))
    zenoh_port = free_tcp_port()
    async with sitl_mock(fleet, free_udp_port(), ["--speedup", f"{speedup:g}"]) as ports:
        config = work / "soak.toml"
        config.write_text(
            f'[gcs]\nlog_dir = "{work}"\n[mocap]\nsource = "none"\n'
            f'[fleet]\norigin = {list(SIM_HOME)}\n'
            f'[zenoh]\nlisten = ["tcp/127.0.0.1:{zenoh_port}"]\nmulticast_scouting = false\n'
            + "".join(f'[[vehicle]]\nsystem_id = {s}\nendpoint = "udpout:127.0.0.1:{p}"\n'
                      for s, p in sorted(ports.items())))
        serve = subprocess.Popen([sys.executable, "-m", "gcs", "serve", "--config", str(config),
                                  "--speedup", f"{speedup:g}"], stdout=subprocess.PIPE,
                                 stderr=subprocess.DEVNULL, text=True)
        try:
            return await _drive(serve, config, work, n, speedup, sim_hours, mission_every_sim_s)
        finally:
            if serve.poll() is None:
                serve.send_signal(signal.SIGINT)
                with contextlib.suppress(subprocess.TimeoutExpired):
                    serve.wait(60)
            if serve.poll() is None:
                serve.kill()


async def _drive(serve: subprocess.Popen[str], config: Path, work: Path, n: int,
                 speedup: float, sim_hours: float, every_sim_s: float) -> dict[str, Any]:
    t0 = time.monotonic()
    while _status(config) is None:
        if time.monotonic() - t0 > 60:
            raise RuntimeError("serve did not answer status within 60 s")
        await asyncio.sleep(1.0)
    t0 = time.monotonic()
    rss: list[tuple[float, float]] = []
    flights: list[subprocess.Popen[str]] = []
    warm: dict[str, Any] | None = None
    k, next_mission_s, next_rss_s = 0, 0.0, 0.0
    end_s = sim_hours * 3600.0 / speedup
    while (now := time.monotonic() - t0) < end_s:
        if now >= next_rss_s:
            rss.append((now * speedup, _rss_mb(serve.pid)))
            next_rss_s += 5.0
        if now >= next_mission_s:
            path = work / f"hop{k}.mission"
            path.write_text(_hop(k % n + 1))
            flights.append(subprocess.Popen([sys.executable, "-m", "gcs", "fly", str(path),
                                             "--config", str(config)],
                                            stdout=subprocess.DEVNULL,
                                            stderr=subprocess.PIPE, text=True))
            k += 1
            next_mission_s += every_sim_s / speedup
        if warm is None and now * speedup >= WARMUP_SIM_S:
            warm = _status(config)
        await asyncio.sleep(0.5)
    final = _status(config)
    outcomes = [(f.wait(120), f.stderr.read() if f.stderr else "") for f in flights]
    codes = [rc for rc, _ in outcomes]
    why = collections.Counter(_reason(err) for rc, err in outcomes if rc != 0)
    warm_rss = [mb for t, mb in rss if t >= WARMUP_SIM_S]
    return {"vehicles": n, "speedup": speedup, "sim_hours": sim_hours,
            "wall_s": round(time.monotonic() - t0, 1), "missions": len(codes),
            "completed": codes.count(0), "failed": codes.count(1), "refused": codes.count(2),
            "rss_start_mb": round(rss[0][1], 1), "rss_warm_mb": round(warm_rss[0], 1)
            if warm_rss else None, "rss_end_mb": round(rss[-1][1], 1),
            "rss_growth_after_warmup_mb": round(warm_rss[-1] - warm_rss[0], 1)
            if warm_rss else None,
            "rss_median_mb": round(statistics.median(mb for _, mb in rss), 1),
            "stats_warm": (warm or {}).get("stats"), "stats_end": (final or {}).get("stats"),
            "metrics": (final or {}).get("metrics"), "not_completed": dict(why.most_common())}


def _reason(stderr: str) -> str:
    """The error line of a flight that did not complete, its numbers masked (so alike count
    together)."""
    lines = [ln for ln in stderr.splitlines() if "error" in ln.lower()] or stderr.splitlines()
    return re.sub(r"\d+(\.\d+)?", "#", lines[-1].strip())[:160] if lines else "(no output)"


def _markdown(r: dict[str, Any], command: str) -> str:
    end = r["stats_end"] or {}
    return "\n".join([
        "## Soak: the fleet service for hours (bench/soak.py)", "",
        f"`{command}`: {r['vehicles']} sitl-mock vehicles and `drca-gcs serve` on one clock "
        f"{r['speedup']:g}x real time, {r['sim_hours']:g} h simulated in {r['wall_s']:g} s of "
        "wall time, a one-vehicle mission from a new `drca-gcs fly` every simulated minute.", "",
        "| missions | completed | failed | refused | RSS start / after warm-up / end [MB] "
        "| growth after warm-up [MB] | ticks | overruns | tick p50 / p99 [ms] | collisions |",
        "|---|---|---|---|---|---|---|---|---|---|",
        f"| {r['missions']} | {r['completed']} | {r['failed']} | {r['refused']} "
        f"| {r['rss_start_mb']} / {r['rss_warm_mb']} / {r['rss_end_mb']} "
        f"| {r['rss_growth_after_warmup_mb']} | {end.get('ticks')} | {end.get('overruns')} "
        f"| {_real_ms(end.get('tick_p50_ms'), r['speedup'])} / "
        f"{_real_ms(end.get('tick_p99_ms'), r['speedup'])} "
        f"| {(r['metrics'] or {}).get('collisions')} |", "",
        "Tick times are real milliseconds (the service's loop clock runs "
        f"{r['speedup']:g}x: its {r['vehicles']} vehicles' 50 Hz ticks come "
        f"{50 * r['speedup']:g} times a real second). Overruns are ticks skipped because "
        "the loop fell behind; collisions are pairs below d_sep over the whole soak.", "",
        *(f"- not completed {count}x: `{reason}`" for reason, count in
          r["not_completed"].items())])


def _real_ms(loop_ms: float | None, speedup: float) -> float | None:
    return None if loop_ms is None else round(loop_ms / speedup, 3)


def main() -> int:
    stop_children_on_sigterm()
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--vehicles", type=int, default=20)
    ap.add_argument("--speedup", type=float, default=10.0)
    ap.add_argument("--sim-hours", type=float, default=2.0)
    ap.add_argument("--mission-every-s", type=float, default=60.0,
                    help="simulated seconds between missions (default 60)")
    ap.add_argument("--write", type=Path, help="update this markdown file's soak section")
    args = ap.parse_args()
    result = asyncio.run(soak(args.vehicles, args.speedup, args.sim_hours,
                              args.mission_every_s))
    print(json.dumps(result, indent=1))
    if args.write:
        command = (f".venv/bin/python bench/soak.py --vehicles {args.vehicles} --speedup "
                   f"{args.speedup:g} --sim-hours {args.sim_hours:g} --write {args.write}")
        write_section(args.write, "soak", _markdown(result, command))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
