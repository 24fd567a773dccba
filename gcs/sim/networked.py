"""Networked simulation: sitl-mock vehicles and mocap in a subprocess, the real daemon beside them.

Everything crosses 127.0.0.1 UDP exactly as with real vehicles: the daemon only sees MAVLink and
mocap datagrams. Ports are chosen at run time (sitl-mock binds free ports and prints them).
"""

from __future__ import annotations

import asyncio
import contextlib
import sys
from collections.abc import AsyncIterator, Callable, Sequence
from pathlib import Path
from typing import Any

from drca_common.truth_log import read_truth
from gcs.app import run_daemon
from gcs.checks import params_for_mission
from gcs.control.summary import run_summary
from gcs.errors import GcsError
from gcs.io.ports import free_udp_port
from gcs.mission.model import Mission
from gcs.procs import terminate
from gcs.settings import (
    FleetSettings,
    MocapSettings,
    Settings,
    ShardSettings,
    VehicleSettings,
    ZenohSettings,
)
from gcs.sim.truth import belief_agrees, grade_truth

SITL_START_TIMEOUT_S = 15.0
#: Where every simulation's vehicles boot and its fleet frame's origin [lat_deg, lon_deg, alt_m
#: AMSL] (sitl-mock's default home, PX4 SITL's): each realistic vehicle's own EKF origin is its
#: boot point, and the daemon puts it into this frame as it would a GPS vehicle's.
SIM_HOME = (47.397742, 8.545594, 488.0)


def sim_fleet() -> FleetSettings:
    """The fleet frame of a simulation: its origin is sitl-mock's --home. (sitl-mock --ideal
    has one shared frame and no EKF origin: fly it with ``FleetSettings()``.)"""
    return FleetSettings(origin=SIM_HOME)


@contextlib.asynccontextmanager
async def sitl_mock(mission_path: Path, mocap_port: int,
                    extra_args: Sequence[str] = ()) -> AsyncIterator[dict[int, int]]:
    """Start sitl-mock for the mission's vehicles; yields {sys_id: port}; stops it on exit."""
    proc = await asyncio.create_subprocess_exec(
        sys.executable, "-m", "sitl_mock", "--mission", str(mission_path), "--base-port", "0",
        "--gcs", "none", "--mocap", f"127.0.0.1:{mocap_port}",
        "--home", ",".join(repr(x) for x in SIM_HOME), *extra_args,
        stdout=asyncio.subprocess.PIPE, stderr=asyncio.subprocess.PIPE)
    ports: dict[int, int] = {}
    try:
        assert proc.stdout is not None
        async with asyncio.timeout(SITL_START_TIMEOUT_S):
            while True:
                line = (await proc.stdout.readline()).decode()
                if not line:
                    err = (await proc.stderr.read()).decode().strip() if proc.stderr else ""
                    raise GcsError(f"sitl-mock exited at start: {err or 'no output'}")
                words = line.split()
                if words[:1] == ["sysid"]:
                    ports[int(words[1])] = int(words[4].rpartition(":")[2])
                elif words[:1] == ["mocap"]:
                    break
        yield ports
    finally:
        await terminate(proc)


async def run_networked(mission: Mission, *, log_path: Path,
                        overrides: dict[str, object] | None = None,
                        command_path: str = "velocity",
                        sitl_args: Sequence[str] = (),
                        zenoh: ZenohSettings | None = None,
                        stop: asyncio.Event | None = None,
                        realtime_priority: int = 0, cpu_latency_us: int | None = None,
                        on_loop: Callable[[Any], None] | None = None,
                        fleet: FleetSettings | None = None,
                        tick_source: str | None = None,
                        shard: ShardSettings | None = None) -> dict[str, Any]:
    """Fly ``mission`` on sitl-mock through the daemon; returns the daemon's JSON summary.

    ``fleet``: the daemon's fleet frame (default :func:`sim_fleet`; ``FleetSettings()`` for
    ``sitl_args=["--ideal"]``, whose vehicles share one frame and report no EKF origin).

    ``zenoh``: telemetry settings (default ``ZenohSettings()``: a peer listening on
    tcp/127.0.0.1:7447; tests pass their own endpoints or ``enabled=False``); ``stop``: set it
    to end the run early (the daemon's SIGINT path: hold, then land);
    ``realtime_priority``, ``cpu_latency_us``, ``tick_source``: the [gcs] keys;
    ``shard``: the daemon is that shard (its Zenoh settings must reach the others).
    """
    mocap_port = free_udp_port()
    truth_path = log_path.with_suffix(".truth")
    truth_path.parent.mkdir(parents=True, exist_ok=True)
    truth_args = ("--truth-log", str(truth_path))
    async with sitl_mock(Path(mission.path), mocap_port, (*sitl_args, *truth_args)) as ports:
        settings = Settings(
            vehicles=tuple(VehicleSettings(sys_id, f"udpout:127.0.0.1:{port}")
                           for sys_id, port in sorted(ports.items())),
            mocap=MocapSettings(source="udp", listen=f"127.0.0.1:{mocap_port}"),
            command_path=command_path, log_dir=log_path.parent,
            fleet=fleet or sim_fleet(),
            zenoh=zenoh or ZenohSettings(), realtime_priority=realtime_priority,
            cpu_latency_us=cpu_latency_us,
            tick_source=tick_source, shard=shard or ShardSettings())
        summary = await run_daemon(settings, mission, log_path=log_path, overrides=overrides,
                                   stop=stop, on_loop=on_loop)
    return with_truth(summary, truth_path, mission, overrides)


def with_truth(summary: dict[str, Any], truth_path: Path, mission: Mission,
               overrides: dict[str, object] | None) -> dict[str, Any]:
    """The daemon's summary with the truth's metrics beside it; completed needs both to agree."""
    params = params_for_mission(mission, overrides)
    try:
        truth = read_truth(truth_path.read_bytes())
    except (OSError, ValueError) as exc:
        raise GcsError(f"{truth_path}: cannot grade the run on the truth: {exc}") from exc
    summary = {**summary, **grade_truth(truth, [v.sys_id for v in mission.vehicles],
                                        params.d_sep_m, params.gamma_m)}
    summary["belief_agrees_with_truth"] = belief_agrees(summary)
    summary["completed"] = bool(summary["completed"] and summary["belief_agrees_with_truth"]
                                and summary["true_collisions"] == 0)
    return run_summary(summary)
