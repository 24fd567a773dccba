"""Composition root of the daemon: opens every adapter, starts the vehicles, flies, shuts down.

Start (nothing flies unless every step succeeds for every vehicle): open the links and the mocap
receiver; wait for each vehicle's heartbeat; ask for its streams; wait until its autopilot is ready
(EKF origin, local position, pre-arm checks: docs/autopilots.md); put every vehicle into the fleet
frame and check it stands at its mission start; stream hold setpoints; switch every vehicle to
offboard and arm them all. A vehicle that is absent or refuses is a one-line
error, and every vehicle already armed is disarmed again on the ground.
Shutdown (mission done or failed, SIGINT/SIGTERM): every vehicle holds for a second, then lands
(``on_shutdown = "land"``) or switches to its hold mode; logs are closed cleanly.
"""

from __future__ import annotations

import asyncio
import contextlib
import dataclasses
import gc
import logging
import math
import os
import struct
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np

from gcs.checks import params_for_mission
from gcs.clock import Clock, LoopClock
from gcs.control.summary import run_summary
from gcs.core.fleet_state import FleetSnapshot
from gcs.daemon import ControlLoop
from gcs.errors import ConfigError, GcsError, LinkTimeout
from gcs.io.geo import IDENTITY, VehicleFrame, frame_between
from gcs.io.mavlink.link import DECODED_MSG_IDS, VehicleLink
from gcs.io.mavlink.tlog import TlogWriter
from gcs.io.mavlink.transport import TransportFactory, Transports, link_stats
from gcs.io.mocap import CompiledMocapTracker, MocapReceiver, MocapTracker
from gcs.io.shard import open_shard
from gcs.io.telemetry import daemon_telemetry
from gcs.kernels import drca_step_for, warm_up_tick
from gcs.log.background import BackgroundFlightLog
from gcs.log.records import params_record
from gcs.mission.model import Mission
from gcs.settings import Settings, VehicleSettings

log = logging.getLogger(__name__)

HOLD_BEFORE_LAND_S = 1.0
LAND_TIMEOUT_S = 30.0


class MissionStartError(GcsError):
    """The mission could not start; nothing flew."""


def vehicles_for(settings: Settings, mission: Mission) -> list[VehicleSettings]:
    """The config's vehicles in the mission's order; a mission vehicle missing is an error."""
    by_id = {v.system_id: v for v in settings.vehicles}
    missing = [v.sys_id for v in mission.vehicles if v.sys_id not in by_id]
    if missing:
        raise ConfigError(f"mission {mission.name}: vehicle(s) {missing} have no [[vehicle]] "
                          f"in the config (configured: {sorted(by_id)})")
    idle = sorted(set(by_id) - {v.sys_id for v in mission.vehicles})
    if idle:
        log.warning("configured vehicle(s) %s are not in mission %s: not connected, neither "
                    "avoided nor avoiding; keep them on the ground (drca-gcs check --config)",
                    idle, mission.name)
    return [by_id[v.sys_id] for v in mission.vehicles]


async def open_adapters(stack: contextlib.AsyncExitStack, settings: Settings,
                        vehicles: list[VehicleSettings], clock: Clock,
                        tlog_path: Path, make_transport: TransportFactory | None = None,
                        kernel: str | None = None
                        ) -> tuple[list[VehicleLink], MocapTracker | None, TlogWriter]:
    """Open the .tlog, one transport per endpoint, one link per vehicle and the mocap source,
    owned by ``stack``. ``make_transport`` replaces the sockets (in-memory transport, tests);
    ``kernel``: the run's ``drca.kernel`` (None: the config's), which picks the mocap ingest.
    The tick's compiled kernels are ready first: a compile with an empty cache takes seconds,
    and with sockets open the telemetry and mocap that queue meanwhile arrive out of turn."""
    warm_up_tick()
    key = bytes.fromhex(settings.signing_key) if settings.signing_key else None
    tlog = stack.enter_context(TlogWriter(tlog_path))
    transports = await stack.enter_async_context(
        Transports(settings.gcs_system_id, key, tlog, make_transport, DECODED_MSG_IDS))
    links = [await stack.enter_async_context(VehicleLink(
        v, await transports.get(v.endpoint, f"vehicle {v.system_id} endpoint"),
        now_s=clock.now_s, link_timeout_s=settings.link_timeout_s))
        for v in vehicles]
    if settings.mocap.source == "none":
        return links, None, tlog
    compiled = (kernel or settings.drca.kernel) == "numba"
    tracker_type = CompiledMocapTracker if compiled else MocapTracker
    tracker = tracker_type([v.body_id for v in vehicles], settings.mocap, clock.now_s)
    receiver = await stack.enter_async_context(MocapReceiver(tracker, settings.mocap.listen))
    if settings.mocap.source == "motioncapture":
        from gcs.io.motioncapture_bridge import start_bridge
        await stack.enter_async_context(start_bridge(settings.mocap, receiver.port))
    return links, tracker, tlog


async def heartbeats(links: list[VehicleLink], tlog: TlogWriter | None = None) -> None:
    """GCS HEARTBEAT to every vehicle at 1 Hz, forever (and the .tlog written out)."""
    while True:
        for link in links:
            link.send_heartbeat()
        if tlog is not None:
            tlog.flush_if_due()
        await asyncio.sleep(1.0)


async def _wait_states(loop: ControlLoop, timeout_s: float) -> None:
    try:
        async with asyncio.timeout(timeout_s):
            while not loop.all_states_known():
                await asyncio.sleep(0.05)
    except TimeoutError as exc:
        assert loop.snapshot is not None
        missing = [loop.ids[i] for i in np.flatnonzero(~loop.snapshot.fresh)]
        raise MissionStartError(f"vehicle(s) {missing}: no position from mocap or telemetry "
                                f"within {timeout_s:g} s") from exc


#: A vehicle whose position has not arrived for this long while its heartbeat does (a reboot
#: resets ArduPilot's message intervals) is asked for its streams again, at most this often [s].
STREAMS_STALE_S, STREAMS_RETRY_S = 2.0, 5.0


async def _request_streams(links: list[VehicleLink]) -> None:
    for link, refused in zip(links, await asyncio.gather(
            *(link.autopilot.request_streams(link) for link in links)), strict=True):
        for reason in refused:
            log.warning("vehicle %d: stream request refused: %s", link.sys_id, reason)


async def keep_streams(links: list[VehicleLink], clock: Clock) -> None:
    """Forever: ask again for the streams of a vehicle that is heard but sends no position
    (rebooted, or reconnected on a new channel)."""
    asked = dict.fromkeys(range(len(links)), clock.now_s())
    while True:
        await asyncio.sleep(0.5)
        now = clock.now_s()
        stale = [i for i, link in enumerate(links)
                 if link.link_up() and now - link.telemetry.position_t_s > STREAMS_STALE_S
                 and now - asked[i] > STREAMS_RETRY_S]
        for i in stale:
            asked[i] = now
            log.warning("vehicle %d: no position for %.1f s with its link up: streams "
                        "requested again", links[i].sys_id, now - links[i].telemetry.position_t_s)
        if stale:
            await _request_streams([links[i] for i in stale])


def _need_origin(settings: Settings) -> bool:
    """With a geodetic fleet frame, each vehicle's local frame is put into it from its EKF
    origin, unless mocap is forwarded to the vehicles (then their local frame is the mocap
    frame, which is the fleet frame). Without ``fleet.origin`` local frames are taken as is."""
    if settings.fleet.origin is None:
        return False
    return settings.mocap.source == "none" or settings.mocap.forward == "none"


async def _wait_ready(links: list[VehicleLink], settings: Settings) -> None:
    need_origin = _need_origin(settings)
    try:
        await asyncio.gather(*(link.autopilot.wait_ready(
            link, need_origin=need_origin, timeout_s=settings.ready_timeout_s,
            progress=log.warning) for link in links))
    except LinkTimeout as exc:
        raise MissionStartError(f"mission cannot start: {exc}") from exc


async def _check_failsafes(links: list[VehicleLink], mode: str) -> None:
    if mode == "off":
        return
    results = await asyncio.gather(*(link.autopilot.check_failsafes(link, mode == "set")
                                     for link in links))
    problems = [line for lines in results for line in lines]
    if problems:
        raise MissionStartError(f"mission cannot start: {problems[0]}"
                                + (f" (and {len(problems) - 1} more)" if len(problems) > 1
                                   else ""))


def _frames(links: list[VehicleLink], settings: Settings) -> list[VehicleFrame]:
    if not _need_origin(settings):
        return [IDENTITY] * len(links)
    assert settings.fleet.origin is not None
    frames = []
    for link in links:
        assert link.telemetry.origin_geo is not None     # _wait_ready waited for it
        frames.append(frame_between(link.telemetry.origin_geo, settings.fleet.origin))
    return frames


#: A vehicle away from its start pad must stay away this long (fresh snapshots every
#: START_RECHECK_S) before the mission is refused: one bad sample costs a sample, not the run [s].
START_CONFIRM_S, START_RECHECK_S = 1.0, 0.1


async def _check_starts(loop: ControlLoop, mission: Mission, tolerance_m: float,
                        rows: list[int] | None = None) -> None:
    """Every vehicle within ``tolerance_m`` (horizontally) of its mission start in one snapshot
    within START_CONFIRM_S, or one line naming the first one that never was. ``rows``: the
    loop's rows of the mission's vehicles (default: the mission's order)."""
    deadline = loop.clock.now_s() + START_CONFIRM_S
    while (problem := _start_problem(loop.take_snapshot(), mission, tolerance_m,
                                     rows)) is not None:
        if loop.clock.now_s() >= deadline:
            raise MissionStartError(f"mission cannot start: {problem}")
        await loop.clock.sleep_until(loop.clock.now_s() + START_RECHECK_S)


def _start_problem(snap: FleetSnapshot, mission: Mission, tolerance_m: float,
                   rows: list[int] | None = None) -> str | None:
    """The first vehicle of ``snap`` farther than ``tolerance_m`` from its start (None: none)."""
    for i, v in zip(rows or range(len(mission.vehicles)), mission.vehicles, strict=True):
        at = snap.pos_ned_m[i, :2]
        start = np.asarray(v.start_ne_m, float)
        dist_m = float(np.linalg.norm(at - start))
        if not dist_m <= tolerance_m:
            return (f"vehicle {v.sys_id} is at (north {at[0]:.2f}, east {at[1]:.2f}) m in the "
                    f"fleet frame, {dist_m:.2f} m from its mission start (north "
                    f"{start[0]:.2f}, east {start[1]:.2f}); fleet.start_tolerance_m is "
                    f"{tolerance_m:g}")
    return None


async def _arm_all(links: list[VehicleLink]) -> None:
    async def one(link: VehicleLink) -> None:
        await link.set_offboard()
        await link.arm(True)

    results = await asyncio.gather(*(one(link) for link in links), return_exceptions=True)
    errors = [r for r in results if isinstance(r, BaseException)]
    if errors:
        await asyncio.gather(*(link.arm(False) for link in links if link.telemetry.armed),
                             return_exceptions=True)
        for err in errors:
            if not isinstance(err, GcsError):
                raise err
        raise MissionStartError(f"mission cannot start: {errors[0]}")


async def _shutdown(loop: ControlLoop, links: list[VehicleLink], action: str) -> None:
    """Hold, then land (or hold mode); wait until airborne vehicles are down."""
    loop.hold_all = True
    await asyncio.sleep(HOLD_BEFORE_LAND_S)
    snap = loop.take_snapshot()
    ground = loop.ground_now(snap.pos_ned_m, snap.vel_ned_m_s)
    airborne = [link for i, link in enumerate(links) if not ground[i] and link.link_up()]
    if not airborne:
        return
    if action == "land":
        loop.landing.update(link.sys_id for link in airborne)
    calls = [link.land() if action == "land" else link.set_hold() for link in airborne]
    for link, res in zip(airborne, await asyncio.gather(*calls, return_exceptions=True),
                         strict=True):
        if isinstance(res, BaseException):
            log.error("vehicle %d: %s on shutdown failed: %s", link.sys_id, action, res)
    if action != "land":
        return
    with contextlib.suppress(TimeoutError):
        async with asyncio.timeout(LAND_TIMEOUT_S):
            while True:
                snap = loop.take_snapshot()
                ground = loop.ground_now(snap.pos_ned_m, snap.vel_ned_m_s)
                idx = [loop.ids.index(link.sys_id) for link in airborne]
                if all(ground[i] for i in idx):
                    return
                await asyncio.sleep(0.1)


def _meta(settings: Settings, mission: Mission, params: Any) -> dict[str, Any]:
    return {
        "kind": "daemon",
        "mission": {"name": mission.name, "path": str(mission.path),
                    "text": Path(mission.path).read_text() if Path(mission.path).is_file()
                    else None},
        "vehicles": {"sys_id": [v.sys_id for v in mission.vehicles],
                     "drca": [bool(v.drca) for v in mission.vehicles]},
        "params": params_record(params),
        "algorithms": ["drca"],
        "command_path": settings.command_path,
        "rate_hz": params.rate_hz,
        "mocap": dataclasses.asdict(settings.mocap),
        "endpoints": {str(v.system_id): v.endpoint for v in settings.vehicles},
    }


@contextlib.contextmanager
def realtime(priority: int) -> Iterator[None]:
    """SCHED_FIFO for this thread while inside, then the scheduler it had.

    Entered after the adapters are open, so Zenoh's threads and child processes keep the default
    scheduler (they would inherit it).
    """
    if priority <= 0:
        yield
        return
    old_policy, old_param = os.sched_getscheduler(0), os.sched_getparam(0)
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
    except OSError as exc:
        log.warning("gcs.realtime_priority %d refused (%s): default scheduler", priority, exc)
        yield
        return
    try:
        yield
    finally:
        os.sched_setscheduler(0, old_policy, old_param)


#: Linux's CPU latency QoS request file (Documentation/power/pm_qos_interface.rst): a value
#: written to it holds while the file stays open.
CPU_LATENCY_QOS = Path("/dev/cpu_dma_latency")


@contextlib.contextmanager
def cpu_latency(latency_us: int | None, device: Path = CPU_LATENCY_QOS) -> Iterator[None]:
    """No CPU enters an idle state slower than ``latency_us`` to leave while inside (None: no
    request). 0 keeps idle CPUs polling, so a tick starts on an awake CPU, for the price of
    idle CPUs that spin (docs/daemon.md, "Real-time scheduling"). Refused (no device, no
    right to write it), it is a warning and the loop flies without it."""
    if latency_us is None:
        yield
        return
    try:
        fd = os.open(device, os.O_WRONLY)
        try:
            os.write(fd, struct.pack("=i", latency_us))
        except OSError:
            os.close(fd)
            raise
    except OSError as exc:
        log.warning("gcs.cpu_latency_us %d refused (%s): no CPU latency request",
                    latency_us, exc)
        yield
        return
    try:
        yield
    finally:
        os.close(fd)                    # the kernel drops the request with the file


@contextlib.contextmanager
def tuned_for_flight(settings: Settings) -> Iterator[None]:
    """What the loop runs under while it flies: ``gcs.realtime_priority``,
    ``gcs.cpu_latency_us`` and the frozen start-up heap. Entered after the adapters are open."""
    with realtime(settings.realtime_priority), cpu_latency(settings.cpu_latency_us), \
            frozen_heap():
        yield


@contextlib.contextmanager
def frozen_heap() -> Iterator[None]:
    """What start-up made (modules, numba's compiled code, Zenoh, the mission, the links) is
    moved out of the cyclic garbage collector's reach while inside (``gc.freeze``), then given
    back.

    A full collection otherwise walks every one of those objects: 52-88 ms at 100 vehicles, three
    ticks lost each time (bench/loop_latency.py). Frozen, it walks only what the run made.
    """
    gc.collect()
    gc.freeze()
    try:
        yield
    finally:
        gc.unfreeze()


async def run_daemon(settings: Settings, mission: Mission, *, log_path: Path,
                     stop: asyncio.Event | None = None, clock: Clock | None = None,
                     overrides: dict[str, object] | None = None,
                     on_loop: Callable[[ControlLoop], None] | None = None,
                     make_transport: TransportFactory | None = None) -> dict[str, Any]:
    """Fly ``mission`` on the configured vehicles; return the JSON summary (docs/cli.md).

    Parameters: the config's [drca], then the mission's ``param`` lines, then ``overrides``.
    ``on_loop`` is called with the control loop once it exists (progress display).
    ``clock`` defaults to the event loop's time (virtual on a test's virtual-time loop,
    docs/daemon.md);
    ``make_transport`` replaces the MAVLink sockets (gcs/io/mavlink/memory.py, tests).
    """
    clock = clock or LoopClock()
    stop = stop or asyncio.Event()
    params = params_for_mission(mission, overrides, base=settings.drca)
    vehicles = vehicles_for(settings, mission)
    drca_step = drca_step_for(params)   # a first compile blocks: before any link is open
    async with contextlib.AsyncExitStack() as stack:
        links, tracker, tlog = await open_adapters(stack, settings, vehicles, clock,
                                                   log_path.with_suffix(".tlog"),
                                                   make_transport, params.kernel)
        writer = stack.enter_context(BackgroundFlightLog(log_path))
        writer.meta(_meta(settings, mission, params))
        loop = ControlLoop(settings, params, mission, links, tracker, clock, writer, tlog,
                           drca_step=drca_step)
        if on_loop is not None:
            on_loop(loop)
        log.info("mission %s: %d vehicles, log %s", mission.name, len(links), log_path)
        telemetry = (await stack.enter_async_context(daemon_telemetry(settings.zenoh, loop,
                                                                      mission))
                     if settings.zenoh.enabled else None)
        if telemetry is not None:
            loop.shard = open_shard(stack, settings, telemetry.session)
        try:
            await asyncio.gather(*(link.wait_heartbeat(settings.connect_timeout_s)
                                   for link in links))
        except LinkTimeout as exc:
            raise MissionStartError(f"mission cannot start: {exc}") from exc
        log.info("heartbeat from every vehicle: %s", [link.sys_id for link in links])
        if tracker is not None and settings.mocap.forward != "none":
            from gcs.io.mocap_forward import forward_mocap
            forwarding = asyncio.create_task(forward_mocap(settings, loop, tracker))
            stack.callback(forwarding.cancel)
        await _request_streams(links)
        await _wait_ready(links, settings)
        await _check_failsafes(links, settings.failsafe)
        frames = _frames(links, settings)
        loop.frame_off_ne_m = np.array([f.offset_ne_m for f in frames])
        loop.frame_rot_ne = np.array([f.rot_ne for f in frames])
        loop.frames_identity = all(f.identity for f in frames)
        if not loop.frames_identity:   # GPS vehicles: heights from where each stands now
            loop.frame_ground_d_m = np.array([
                link.telemetry.pos_ned_m[2] if v.start_alt_m == 0.0 else 0.0
                for link, v in zip(links, mission.vehicles, strict=True)])
        for i, (link, f) in enumerate(zip(links, frames, strict=True)):
            if not f.identity:
                writer.event(0.0, "vehicle_frame", vehicle=link.sys_id,
                             origin=list(link.telemetry.origin_geo or ()),
                             offset_ne_m=f.offset_ne_m.round(3).tolist(),
                             ground_down_m=round(float(loop.frame_ground_d_m[i]), 3))
        await _wait_states(loop, settings.connect_timeout_s)
        await _check_starts(loop, mission, settings.fleet.start_tolerance_m)
        log.info("position of every vehicle known (sources %s)", sorted(set(loop.snapshot.source))
                 if loop.snapshot is not None else "?")
        start_error: MissionStartError | None = None
        stack.enter_context(tuned_for_flight(settings))
        async with asyncio.TaskGroup() as group:
            tasks = [group.create_task(heartbeats(links, tlog)),
                     group.create_task(keep_streams(links, clock)),
                     group.create_task(loop.run_loop(clock.now_s())),
                     group.create_task(loop.run_commands())]
            if telemetry is not None:
                tasks.append(group.create_task(telemetry.run()))
            try:
                await asyncio.sleep(0.5)          # setpoints stream before offboard (PX4 rule)
                log.info("offboard and arm: %s", [link.sys_id for link in links])
                await _arm_all(links)
            except MissionStartError as exc:
                start_error = exc
            else:
                log.info("every vehicle armed: mission %s started", mission.name)
                loop.start()
                writer.event(loop.state.t_s, "mission_started")
                done = asyncio.create_task(loop.state.done.wait())
                stopped = asyncio.create_task(stop.wait())
                await asyncio.wait({done, stopped}, return_when=asyncio.FIRST_COMPLETED)
                for t in (done, stopped):
                    t.cancel()
                if stop.is_set() and not loop.state.done.is_set():
                    loop.state.failure = "stopped by signal"
                    writer.event(loop.state.t_s, "stopped_by_signal")
                if not loop.state.completed:
                    log.info("shutdown: hold %g s, then %s", HOLD_BEFORE_LAND_S,
                             settings.on_shutdown)
                    await _shutdown(loop, links, settings.on_shutdown)
            finally:
                for task in tasks:
                    task.cancel()
        if start_error is not None:
            writer.event(loop.state.t_s, "start_failed", error=str(start_error))
            raise start_error
        writer.event(loop.state.t_s, "run_finished", completed=loop.state.completed,
                     failure=loop.state.failure)
        log.info("run finished at t %.1f s: completed %s, failure %s", loop.state.t_s,
                 loop.state.completed, loop.state.failure)
        tlog.close()        # the .tlog holds exactly the frames the summary's link_stats count
        return _summary(loop, mission, log_path)


def _summary(loop: ControlLoop, mission: Mission, log_path: Path) -> dict[str, Any]:
    m = loop.metrics
    finite = math.isfinite(m.min_separation_m)
    return run_summary({
        "mission": mission.name, "vehicles": len(loop.links),
        "duration_s": round(loop.state.t_s, 3),
        "completed": loop.state.completed, "collisions": m.collisions,
        "min_separation_m": m.min_separation_m if finite else None,
        "min_margin_m": m.min_margin_m if finite else None,
        "conflict_reentries": m.conflict_reentries, "max_speed_m_s": loop.max_speed_m_s,
        "log": str(log_path), "failed": loop.state.failure, "method": "drca",
        "lost_vehicles": sorted(loop.state.lost), "velocity_alarms": sorted(loop.state.alarms),
        "ticks": loop.stats.ticks, "overruns": loop.stats.overruns,
        "max_tick_ms": round(loop.stats.max_tick_s * 1e3, 3),
        **loop.stats.latency_ms(),
        "rejected": _rejected(loop),
        "shard": loop.shard.stats() if loop.shard is not None else None,
        "link_stats": link_stats(list({id(link.transport): link.transport
                                       for link in loop.links}.values())),
    })


def _rejected(loop: ControlLoop) -> dict[str, int]:
    """What the input gates dropped and the loop refused or survived, over the run."""
    out = {"telemetry_samples": int(loop.fusion.rejected_telemetry.sum()),
           "mocap_samples": int(loop.fusion.rejected_mocap.sum()), **loop.rejected}
    if loop.tracker is not None:
        st = loop.tracker.stats
        out.update(mocap_bad_datagrams=st.bad_datagrams, mocap_future_frames=st.future_frames,
                   mocap_late_frames=st.late_frames, mocap_implausible_bodies=st.implausible_bodies,
                   mocap_clock_resyncs=st.clock_resyncs)
    return out
