"""Composition root of ``drca-gcs serve``: the fleet service (docs/daemon.md, "The fleet service").

Opens a link to every configured vehicle and the mocap receiver; connects each vehicle when it
appears (heartbeat, streams, ready, its frame), never failing at start for an absent one; runs
the 50 Hz loop over the whole fleet, the telemetry publisher, the command queryables and the
run-progress publisher in one TaskGroup until ``stop`` is set. Shutdown: every run ends
("service stopping"), every airborne vehicle lands, then the links close.
"""

from __future__ import annotations

import asyncio
import contextlib
import dataclasses
import logging
from pathlib import Path
from typing import Any

import zenoh

from gcs.app import (
    LAND_TIMEOUT_S,
    _frames,
    _need_origin,
    _request_streams,
    heartbeats,
    keep_streams,
    open_adapters,
    tuned_for_flight,
)
from gcs.clock import Clock, LoopClock
from gcs.errors import LinkTimeout
from gcs.io.mavlink.autopilots import ON_GROUND
from gcs.io.shard import open_shard
from gcs.io.telemetry import TelemetryPublisher
from gcs.io.zenoh_session import Keys, dumps
from gcs.log.background import BackgroundFlightLog
from gcs.service.commands import CommandServer
from gcs.service.loop import ServiceLoop
from gcs.service.service import FleetService
from gcs.settings import Settings

log = logging.getLogger(__name__)

#: Run progress is put on ``run/<id>`` this often [s].
PROGRESS_PERIOD_S = 1.0
#: A vehicle absent at start is waited for in slices this long (a line each) [s].
CONNECT_SLICE_S = 30.0


async def connect_vehicle(loop: ServiceLoop, i: int, settings: Settings) -> None:
    """Wait for vehicle row ``i`` as long as it takes; then streams, readiness and its frame."""
    link = loop.links[i]
    while True:
        try:
            await link.wait_heartbeat(CONNECT_SLICE_S)
            await _request_streams([link])
            await link.autopilot.wait_ready(link, need_origin=_need_origin(settings),
                                            timeout_s=settings.ready_timeout_s,
                                            progress=log.warning)
            break
        except LinkTimeout as exc:
            log.warning("%s; still waiting", exc)
    frame = _frames([link], settings)[0]
    if not frame.identity:
        loop.frame_off_ne_m[i], loop.frame_rot_ne[i] = frame.offset_ne_m, frame.rot_ne
        grounded = link.telemetry.landed_state in (None, ON_GROUND)
        loop.frame_ground_d_m[i] = link.telemetry.pos_ned_m[2] if grounded else 0.0
        loop.frames_identity = False
    loop.frame_known[i] = True
    loop.ready[i] = True
    loop._event(loop.state.t_s, "vehicle_connected", vehicle=link.sys_id,
                autopilot=link.autopilot.name)
    log.info("vehicle %d connected (%s)", link.sys_id, link.autopilot.name)


class RunPublisher:
    """Puts each run's progress (1 Hz) and final summary on ``drca/<fleet>/run/<id>``."""

    def __init__(self, session: zenoh.Session, keys: Keys, loop: ServiceLoop) -> None:
        self.session, self.keys, self.loop = session, keys, loop
        loop.run_sinks.append(self.finished)

    def _put(self, run_id: str, message: dict[str, Any]) -> None:
        try:
            self.session.put(self.keys.run(run_id), dumps({"run": run_id, **message}),
                             encoding=zenoh.Encoding.APPLICATION_JSON)
        except zenoh.ZError as exc:
            log.warning("zenoh: put on run/%s failed: %s", run_id, exc)

    def finished(self, run_id: str, summary: dict[str, Any]) -> None:
        self._put(run_id, {"state": "finished", "summary": summary})

    async def run(self) -> None:
        while True:
            await asyncio.sleep(PROGRESS_PERIOD_S)
            for run_id, run in list(self.loop.fleet.runs.items()):
                self._put(run_id, {"state": "running", "t_s": round(run.t_s - run.t0_s, 3),
                                   "phase": dict(zip(map(str, run.sys_ids), run.phase,
                                                     strict=False))})


async def _shutdown(service: FleetService) -> None:
    """Every run ends, every airborne vehicle lands and is disarmed (bounded wait)."""
    loop = service.loop
    for run_id in list(loop.fleet.runs):
        loop.end_run(run_id, "service stopping")
    landing = [service.ids.index(s) for s in service.land([])]
    if not landing:
        return
    log.info("shutdown: landing %s", [service.ids[i] for i in landing])

    def down(i: int) -> bool:
        link = loop.links[i]
        return not link.link_up() or (bool(loop.on_ground[i]) and not link.telemetry.armed)

    with contextlib.suppress(TimeoutError):
        async with asyncio.timeout(LAND_TIMEOUT_S):
            while not all(down(i) for i in landing):
                await asyncio.sleep(0.1)


async def run_service(settings: Settings, *, log_path: Path, stop: asyncio.Event,
                      clock: Clock | None = None,
                      on_service: Any = None) -> dict[str, Any]:
    """Serve until ``stop``; returns the service's closing status (fleet metrics, runs)."""
    clock = clock or LoopClock()
    zenoh_settings = dataclasses.replace(settings.zenoh, enabled=True)  # commands need it
    async with contextlib.AsyncExitStack() as stack:
        links, tracker, tlog = await open_adapters(stack, settings, list(settings.vehicles),
                                                   clock, log_path.with_suffix(".tlog"))
        writer = stack.enter_context(BackgroundFlightLog(log_path,
                                                         rotate_every_s=settings.log_rotate_s))
        writer.meta({"kind": "serve", "vehicles": {"sys_id": [v.system_id
                                                              for v in settings.vehicles]},
                     "command_path": settings.command_path, "rate_hz": settings.drca.rate_hz,
                     "endpoints": {str(v.system_id): v.endpoint for v in settings.vehicles}})
        loop = ServiceLoop(settings, settings.drca, links, tracker, clock, writer,
                           log_path=str(log_path))
        service = FleetService(settings, loop)
        telemetry = await stack.enter_async_context(TelemetryPublisher(
            zenoh_settings, loop, None, status_extra=service.status))
        keys = Keys(zenoh_settings.fleet)
        loop.shard = open_shard(stack, settings, telemetry.session)
        commands = CommandServer(telemetry.session, keys, service)
        runs = RunPublisher(telemetry.session, keys, loop)
        if on_service is not None:
            on_service(service, commands)
        stack.enter_context(tuned_for_flight(settings))
        log.info("serving %d vehicles on drca/%s/ (log %s)", len(links), keys.fleet, log_path)
        async with asyncio.TaskGroup() as group:
            tasks = [group.create_task(heartbeats(links, tlog)),
                     group.create_task(keep_streams(links, clock)),
                     group.create_task(loop.run_loop(clock.now_s())),
                     group.create_task(loop.run_commands()),
                     group.create_task(telemetry.run()),
                     group.create_task(commands.run()),
                     group.create_task(runs.run())]
            tasks += [group.create_task(connect_vehicle(loop, i, settings))
                      for i in range(len(links))]
            if tracker is not None and settings.mocap.forward != "none":
                from gcs.io.mocap_forward import forward_mocap
                tasks.append(group.create_task(forward_mocap(settings, loop, tracker)))
            try:
                await stop.wait()
                await _shutdown(service)
            finally:
                for task in tasks:
                    task.cancel()
        status = service.status()
        writer.event(loop.state.t_s, "service_stopped")
    return status

