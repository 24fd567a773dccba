"""What Zenoh telemetry costs the daemon: CPU of publishing N vehicles at 20 Hz, and latency.

The real ControlLoop ticks at 50 Hz on N = 100 vehicles hovering on a grid (fake MAVLink links,
no sockets), with the real TelemetryPublisher beside it in one event loop, as in the daemon.
A subscriber runs in a separate process with its own session (explicit 127.0.0.1 endpoints, no
multicast) and measures publish-to-receive latency: receive time minus the sample's
``wall_time_unix_s`` (stamped once per publishing cycle, before its first put).

Process CPU (``time.process_time``: every thread, Zenoh's included) is measured in alternating
windows, loop only then loop + publishing, repeated; both with the session open and the
subscriber connected, so the difference is the cost of publishing itself.

    .venv/bin/python bench/telemetry_cost.py [--vehicles 100] [--window-s 5] [--repeats 2]
        [--write BENCHMARKS.md]
"""

from __future__ import annotations

import argparse
import asyncio
import json
import platform
import statistics
import sys
import time
from pathlib import Path

import numpy as np
from pymavlink.dialects.v20 import common as mav

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from bench.report import stop_children_on_sigterm, write_section
from gcs.clock import MonotonicClock
from gcs.core.fleet_state import FleetSnapshot
from gcs.core.params import DrcaParams
from gcs.daemon import ControlLoop
from gcs.io.mavlink.autopilots import PX4
from gcs.io.mavlink.link import VehicleLink
from gcs.io.ports import free_tcp_port
from gcs.io.telemetry import CHUNK_VEHICLES, daemon_telemetry
from gcs.io.zenoh_session import Keys
from gcs.mission import parse_mission
from gcs.settings import MocapSettings, Settings, VehicleSettings, ZenohSettings

FLEET = "bench"
SPACING_M = 3.0


def fake_link(sys_id: int, pos_ned_m: np.ndarray, clock: MonotonicClock) -> VehicleLink:
    """A real VehicleLink without a transport (its setpoints go nowhere), armed in OFFBOARD
    at ``pos_ned_m``."""
    link = VehicleLink(VehicleSettings(sys_id, "udpout:127.0.0.1:9"), None,  # type: ignore[arg-type]
                       now_s=clock.now_s)
    t = link.telemetry
    t.autopilot, t.base_mode = mav.MAV_AUTOPILOT_PX4, mav.MAV_MODE_FLAG_SAFETY_ARMED
    t.custom_mode = PX4.OFFBOARD
    t.pos_ned_m, t.vel_ned_m_s = pos_ned_m, np.zeros(3)
    return link


class FreshLoop(ControlLoop):
    """Every fake link heard and every position fresh at each snapshot."""

    def take_snapshot(self) -> FleetSnapshot:
        now = self.clock.now_s()
        self.telemetry.heartbeat_t_s[:] = self.telemetry.position_t_s[:] = now
        return super().take_snapshot()


def build_loop(n: int, zenoh: ZenohSettings) -> ControlLoop:
    cols = int(np.ceil(np.sqrt(n)))
    starts = [((i // cols) * SPACING_M, (i % cols) * SPACING_M) for i in range(n)]
    text = "".join(f"vehicle {i + 1}, start => ({a}, {b});\n" for i, (a, b) in enumerate(starts))
    text += "".join(f"takeoff {i + 1}, alt => 1;\n" for i in range(n))
    mission = parse_mission(text, "<bench>")
    clock = MonotonicClock()
    links = [fake_link(i + 1, np.array([a, b, -1.0]), clock) for i, (a, b) in enumerate(starts)]
    settings = Settings(vehicles=tuple(VehicleSettings(i + 1, "udpout:127.0.0.1:9")
                                       for i in range(n)),
                        mocap=MocapSettings(source="none"), zenoh=zenoh)
    return FreshLoop(settings, DrcaParams(), mission, links, None, clock, None)


async def window(loop: ControlLoop, seconds: float, publisher=None) -> dict[str, float]:
    """Run the loop (and the publisher) for ``seconds``; CPU share and loop timing."""
    loop.stats.timing.clear()
    ticks0, overruns0 = loop.stats.ticks, loop.stats.overruns
    if publisher is not None:
        publisher.cycle_s.clear()
        publisher.hold_s.clear()
    cpu0, wall0 = time.process_time(), time.perf_counter()
    async with asyncio.TaskGroup() as group:
        tasks = [group.create_task(loop.run_loop(loop.clock.now_s()))]
        if publisher is not None:
            tasks.append(group.create_task(publisher.run()))
        await asyncio.sleep(seconds)
        for task in tasks:
            task.cancel()
    cpu, wall = time.process_time() - cpu0, time.perf_counter() - wall0
    t = loop.stats.timing.array()
    return {"cpu": cpu / wall, "ticks": loop.stats.ticks - ticks0,
            "overruns": loop.stats.overruns - overruns0,
            "jitter_p99_ms": float(np.percentile(t[:, 1] - t[:, 0], 99)) * 1e3,
            "cycles": list(publisher.cycle_s) if publisher else [],
            "holds": list(publisher.hold_s) if publisher else [], "wall": wall}


async def subscriber_process(endpoint: str, n: int) -> asyncio.subprocess.Process:
    return await asyncio.create_subprocess_exec(
        sys.executable, __file__, "--subscribe", endpoint, "--vehicles", str(n),
        stdin=asyncio.subprocess.PIPE, stdout=asyncio.subprocess.PIPE)


def subscribe(endpoint: str, n: int) -> None:
    """The receiving side: latencies of every state/drca sample until stdin closes."""
    import zenoh

    config = zenoh.Config()
    config.insert_json5("mode", '"peer"')
    config.insert_json5("scouting/multicast/enabled", "false")
    config.insert_json5("connect/endpoints", json.dumps([endpoint]))
    latency: list[float] = []

    def on_sample(sample: zenoh.Sample) -> None:
        now = time.time()
        latency.append(now - json.loads(sample.payload.to_bytes())["wall_time_unix_s"])

    with zenoh.open(config) as session:
        session.declare_subscriber(f"{Keys(FLEET).root}/vehicle/*/*", on_sample)
        print("ready", flush=True)
        sys.stdin.read()
    print(json.dumps(latency))


async def measure(n: int, window_s: float, repeats: int) -> dict:
    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    zenoh = ZenohSettings(enabled=True, fleet=FLEET, listen=(endpoint,),
                          multicast_scouting=False, rate_hz=20.0)
    loop = build_loop(n, zenoh)
    async with daemon_telemetry(zenoh, loop, loop.mission) as publisher:
        sub = await subscriber_process(endpoint, n)
        assert sub.stdout is not None and sub.stdin is not None
        await sub.stdout.readline()
        await asyncio.sleep(1.0)                              # the subscription propagates
        off, on = [], []
        for _ in range(repeats):
            off.append(await window(loop, window_s))
            on.append(await window(loop, window_s, publisher))
        sub.stdin.close()
        latency = json.loads(await sub.stdout.read())
        await sub.wait()
    return {"off": off, "on": on, "latency": np.array(latency)}


def report(n: int, window_s: float, result: dict) -> str:
    off, on, lat = result["off"], result["on"], result["latency"] * 1e3
    cpu_off = statistics.median(w["cpu"] for w in off) * 100
    cpu_on = statistics.median(w["cpu"] for w in on) * 100
    cycles = np.array([c for w in on for c in w["cycles"]]) * 1e3
    holds = np.array([c for w in on for c in w["holds"]]) * 1e3
    on_s = sum(w["wall"] for w in on)
    expected = 2 * n * 20.0 * on_s
    row = "| {} | {} | {} |"
    lines = [
        "## telemetry_cost", "",
        f"Zenoh telemetry of {n} vehicles (state + drca keys at 20 Hz each: "
        f"{2 * n * 20} samples/s) beside the real 50 Hz ControlLoop in one event loop; "
        f"alternating {window_s:g} s windows x {len(on)}, medians. Subscriber in a separate "
        f"process and session over tcp/127.0.0.1. Python {platform.python_version()}, "
        f"`bench/telemetry_cost.py`.", "",
        "| | loop only | loop + publishing |", "|---|---|---|",
        row.format("process CPU [% of one core]", f"{cpu_off:.1f}", f"{cpu_on:.1f}"),
        row.format("**publishing cost** [% of one core] (target < 10)", "",
                   f"**{cpu_on - cpu_off:.1f}**"),
        row.format("tick jitter p99 [ms]",
                   f"{statistics.median(w['jitter_p99_ms'] for w in off):.2f}",
                   f"{statistics.median(w['jitter_p99_ms'] for w in on):.2f}"),
        row.format("ticks skipped (overruns)", sum(w["overruns"] for w in off),
                   sum(w["overruns"] for w in on)),
        "",
        f"One publishing cycle (all {n} vehicles, both keys) takes p50 "
        f"{np.percentile(cycles, 50):.2f} ms, p99 {np.percentile(cycles, 99):.2f} ms; it yields "
        f"to the event loop every {CHUNK_VEHICLES} vehicles, so the longest it holds the loop "
        f"at once is p50 {np.percentile(holds, 50):.2f} ms, p99 {np.percentile(holds, 99):.2f} "
        f"ms, max {holds.max():.2f} ms (the tick period is 20 ms).", "",
        f"Publish-to-receive latency over {lat.size} samples "
        f"({lat.size / expected:.1%} of the {expected:.0f} published): "
        f"**median {np.median(lat):.2f} ms, p99 {np.percentile(lat, 99):.2f} ms** "
        f"(from the cycle's timestamp, so it includes the cycle's own serialisation).",
    ]
    return "\n".join(lines) + "\n"


def main() -> None:
    stop_children_on_sigterm()
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--vehicles", type=int, default=100)
    parser.add_argument("--window-s", type=float, default=5.0)
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument("--write", type=Path, help="update this markdown file's section")
    parser.add_argument("--subscribe", metavar="ENDPOINT", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.subscribe:
        subscribe(args.subscribe, args.vehicles)
        return
    result = asyncio.run(measure(args.vehicles, args.window_s, args.repeats))
    body = report(args.vehicles, args.window_s, result)
    print(body)
    if args.write:
        write_section(args.write, "telemetry_cost", body)


if __name__ == "__main__":
    main()
