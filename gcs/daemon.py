"""The ground-station daemon: mocap and MAVLink in, DRCA at 50 Hz, setpoints out (docs/daemon.md).

Per tick, from one frozen snapshot (gcs.core.fleet_state): mission executor -> v_d -> command
path (u_d -> DRCA -> setpoint) -> SET_POSITION_TARGET_LOCAL_NED to every vehicle that can use it.
The loop runs on a monotonic deadline; an overrun skips ticks (counted), it never queues them.
Mission commands (offboard, arm, disarm, land) go through MAVLink with acknowledgement on their
own task, so a slow vehicle never stalls the loop.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from gcs.clock import Clock
from gcs.core.command import DrcaStep, run_path, setpoints_sane
from gcs.core.drca import MODE_NAMES
from gcs.core.fleet_state import FleetSnapshot, StateFusion, airborne
from gcs.core.monitor import VelocityMonitor
from gcs.core.params import DrcaParams
from gcs.core.separation import SeparationTracker
from gcs.errors import GcsError
from gcs.io.mavlink.link import VehicleLink
from gcs.io.mavlink.tlog import TlogWriter
from gcs.io.mocap import MocapTracker
from gcs.kernels import drca_step_for
from gcs.log.flightlog import FlightLogWriter
from gcs.log.records import tick_record
from gcs.mission.executor import MissionExecutor
from gcs.mission.model import Mission
from gcs.settings import Settings

log = logging.getLogger(__name__)

#: Ticks of timing kept for the latency percentiles (10 minutes at 50 Hz).
TIMING_WINDOW_TICKS = 30_000

#: Rate limit of events that can repeat every tick (setpoint_refused, send_failed, ...) [s].
EVENT_INTERVAL_S = 1.0

#: Below this height and vertical speed a vehicle counts as on the ground [m], [m/s].
GROUND_ALT_M, GROUND_VD_M_S = 0.08, 0.2


def _rows(arr: np.ndarray) -> list[Any]:
    """(N, ...) array -> N Python values or nested lists, NaN/inf as None (JSON-ready)."""
    arr = np.asarray(arr, dtype=float)
    finite = np.isfinite(arr)
    return arr.tolist() if finite.all() else np.where(finite, arr, None).tolist()


def res_mode(mode: int) -> str:
    return MODE_NAMES[int(mode)]


@dataclass
class LoopStats:
    ticks: int = 0
    overruns: int = 0
    """Ticks skipped because the loop fell behind its deadline."""
    max_tick_s: float = 0.0
    timing: deque[tuple[float, float, float, float]] = field(
        default_factory=lambda: deque(maxlen=TIMING_WINDOW_TICKS))
    """Per tick of the last TIMING_WINDOW_TICKS: (deadline, start, setpoints sent, newest mocap
    arrival) [s; loop clock]. A ring buffer: a daemon that runs for days keeps 10 minutes."""

    def latency_ms(self) -> dict[str, float | None]:
        """Medians and p99s of jitter, tick compute, and mocap arrival -> setpoints out."""
        if not self.timing:
            return {}
        t = np.array(self.timing)
        out: dict[str, float | None] = {}
        for name, values in (("jitter", t[:, 1] - t[:, 0]), ("tick", t[:, 2] - t[:, 1]),
                             ("mocap_to_setpoint", t[:, 2] - t[:, 3])):
            values = values[np.isfinite(values)]
            for q, label in ((50, "p50"), (99, "p99")):
                out[f"{name}_{label}_ms"] = (round(float(np.percentile(values, q)) * 1e3, 3)
                                             if values.size else None)
        return out


@dataclass
class RunState:
    """What the daemon knows about how the run is going (read by telemetry and the summary)."""

    started: bool = False
    done: asyncio.Event = field(default_factory=asyncio.Event)
    failure: str | None = None
    lost: set[int] = field(default_factory=set)
    alarms: set[int] = field(default_factory=set)
    completed: bool = False
    t_s: float = 0.0


class ControlLoop:
    """The 50 Hz loop and its mission-command worker, for one mission on N vehicles."""

    def __init__(self, settings: Settings, params: DrcaParams, mission: Mission,
                 links: list[VehicleLink], tracker: MocapTracker | None, clock: Clock,
                 writer: FlightLogWriter | None, tlog: TlogWriter | None = None,
                 drca_step: DrcaStep | None = None) -> None:
        self.settings, self.params, self.mission = settings, params, mission
        self.links, self.tracker, self.clock, self.writer = links, tracker, clock, writer
        self.tlog = tlog
        n = len(links)
        self.ids = [link.sys_id for link in links]
        self.executor = MissionExecutor(mission, s_max_m_s=params.s_max_m_s)
        self.drca_step = drca_step or drca_step_for(params)  # compiled now, not in a tick
        self.active = np.array([v.drca for v in mission.vehicles], bool)
        self.fusion = StateFusion(n, params.d_sep_m)
        self.monitor = VelocityMonitor(n)
        self.metrics = SeparationTracker(n, params.d_sep_m, radius_m=params.gamma_m)
        self.stats = LoopStats()
        self.state = RunState()
        self.commands: asyncio.Queue[tuple[int, str]] = asyncio.Queue(maxsize=256)
        self.max_speed_m_s = 0.0
        self._was_up = np.ones(n, bool)
        self.link_up = np.zeros(n, bool)
        self.tel_vel_ned_m_s = np.full((n, 3), np.nan)
        """(N, 3) each vehicle's own reported velocity, as of the last snapshot [m/s; NED]."""
        self.tel_age_s = np.full(n, np.inf)
        """(N,) age of each vehicle's last LOCAL_POSITION_NED, as of the last snapshot [s]."""
        """(N,) heartbeat within link_timeout_s, as of the last snapshot."""
        self._conflict = np.zeros(n, bool)
        self._start_ne = np.array([[*v.start_ne_m, -v.start_alt_m] for v in mission.vehicles])
        self.snapshot: FleetSnapshot | None = None
        self.last_output = None
        self.event_sinks: list[Callable[[float, str, dict[str, object]], None]] = []
        """Called with (t_s, kind, fields) for every event, after the flight log."""
        self.sent_s = np.nan
        """When this tick's last setpoint left [s; loop clock]."""
        self.hold_all = False
        """Shutdown: the mission stops and every vehicle is commanded to hold still."""
        self.landing: set[int] = set()
        """Vehicles landing on their own (MAV_CMD_NAV_LAND): no more setpoints."""
        self.rejected = {"setpoints": 0, "send_errors": 0, "tick_errors": 0}
        """Counts of what the loop refused or survived (the summary's ``rejected``)."""
        self._limited: dict[tuple[str, object], tuple[float, int]] = {}

    # ---- snapshot ------------------------------------------------------------------------
    def take_snapshot(self) -> FleetSnapshot:
        now = self.clock.now_s()
        n = len(self.links)
        if self.tracker is not None:
            m_pos, m_vel = self.tracker.filter.pos_m, self.tracker.filter.vel_m_s
            m_age = self.tracker.age_s()
        else:
            m_pos, m_vel, m_age = np.zeros((n, 3)), np.zeros((n, 3)), np.full(n, np.inf)
        tel = [link.telemetry for link in self.links]
        self.link_up = np.array([link.link_up() for link in self.links])
        self.tel_vel_ned_m_s = np.array([t.vel_ned_m_s for t in tel])
        self.tel_age_s = np.array([now - t.position_t_s for t in tel])
        snap = self.fusion.fuse(
            now, mocap_pos=m_pos.copy(), mocap_vel=m_vel.copy(), mocap_age_s=m_age,
            mocap_timeout_s=self.settings.mocap.timeout_s,
            tel_pos=np.array([t.pos_ned_m for t in tel]), tel_vel=self.tel_vel_ned_m_s,
            tel_age_s=self.tel_age_s, tel_timeout_s=self.settings.telemetry_timeout_s,
            link_up=self.link_up)
        self.snapshot = snap
        return snap

    def all_states_known(self) -> bool:
        return bool(self.take_snapshot().fresh.all())

    # ---- one tick ------------------------------------------------------------------------
    def tick(self, t_s: float) -> None:
        snap = self.take_snapshot()
        # The fusion gate lets only finite, plausible samples through; this is the last line:
        # DRCA never sees a non-finite value (a vehicle never seen sits on its start pad).
        known = np.isfinite(snap.pos_ned_m).all(axis=1) & np.isfinite(snap.vel_ned_m_s).all(axis=1)
        pos = np.where(known[:, None], snap.pos_ned_m, self._start_ne)
        vel = np.where(known[:, None], snap.vel_ned_m_s, 0.0)
        self._watch_links(t_s)
        on_ground = (-pos[:, 2] < GROUND_ALT_M) & (np.abs(vel[:, 2]) < GROUND_VD_M_S)
        if self.state.started and not self.hold_all:
            guidance = self.executor.tick(t_s, pos, vel, on_ground)
            v_d, phase = guidance.vel_des_ned_m_s, guidance.phase
            for index, action in guidance.actions:
                self._enqueue(index, action)
            if (guidance.completed or guidance.failed) and not self.state.done.is_set():
                self.state.completed = guidance.completed and not self.state.lost \
                    and not self.state.alarms
                self.state.failure = guidance.failed
                self.state.done.set()
        else:
            v_d, phase = np.zeros_like(pos), ("ground",) * len(pos)
        present = airborne(pos) & known
        out = run_path(self.settings.command_path, pos, vel, v_d, self.params,
                       active=self.active, present=present, d_sep_m=snap.d_sep_m,
                       drca_step=self.drca_step)
        self._check_velocity(snap, out.setpoint_vel_ned_m_s[:, :2])
        self._send_setpoints(out, snap)
        self.sent_s = self.clock.now_s()
        started = self.metrics.update(pos[:, :2], present, out.drca.in_bound, out.drca.conflict)
        self.max_speed_m_s = max(self.max_speed_m_s,
                                 float(np.linalg.norm(vel[:, :2], axis=1).max()))
        self.last_output = out
        self.state.t_s = t_s
        if self.writer is not None:
            rec = tick_record(out, pos, vel, present, phase)
            rec["source"], rec["age_s"] = list(snap.source), snap.age_s
            self.writer.tick(t_s, rec)
        for i, j in started:
            self._event(t_s, "separation_below_d_sep", vehicles=[self.ids[i], self.ids[j]])
        conflict = out.drca.conflict
        for i in np.flatnonzero(conflict != self._conflict):
            self._event(t_s, "conflict_entered" if conflict[i] else "conflict_left",
                        vehicle=self.ids[i])
        self._conflict = conflict.copy()
        if self.tlog is not None:
            self.tlog.flush_if_due()     # after the setpoints are out, in the tick's slack

    def _usable(self, snap: FleetSnapshot) -> np.ndarray:
        """Vehicles that get setpoints: fresh state, link up, no alarm, not lost or landing."""
        excluded = self.state.lost | self.state.alarms | self.landing
        return snap.fresh & self.link_up & ~np.isin(self.ids, list(excluded))

    def _send_setpoints(self, out, snap: FleetSnapshot) -> None:
        usable = self._usable(snap)
        sane = setpoints_sane(out, self.params)
        for i in np.flatnonzero(usable & ~sane):
            self.rejected["setpoints"] += 1
            self._event_limited(self.state.t_s, "setpoint_refused", vehicle=self.ids[i],
                                reason="non-finite or absurd: zero-velocity hold sent")
        for i in np.flatnonzero(usable):
            link = self.links[i]
            try:
                if not sane[i]:
                    link.send_velocity(np.zeros(3))
                elif out.path == "velocity":
                    link.send_velocity(out.setpoint_vel_ned_m_s[i])
                else:
                    link.send_accel(out.setpoint_acc_ned_m_s2[i, :2],
                                    out.setpoint_vel_ned_m_s[i, 2])
            except Exception as exc:   # one vehicle's link must never stop the others' setpoints
                self.rejected["send_errors"] += 1
                self._event_limited(self.state.t_s, "send_failed", vehicle=self.ids[i],
                                    error=f"{type(exc).__name__}: {exc}")

    def _hold_everyone(self) -> None:
        """Zero-velocity setpoints to every vehicle with a link (after a failed tick)."""
        for link in self.links:
            with contextlib.suppress(Exception):
                if link.link_up():
                    link.send_velocity(np.zeros(3))

    def _watch_links(self, t_s: float) -> None:
        up = self.link_up
        for i in np.flatnonzero(self._was_up & ~up):
            sys_id = self.ids[i]
            self.state.lost.add(sys_id)
            self.executor.abandon(sys_id)
            self._event(t_s, "link_lost", vehicle=sys_id)
            log.warning("vehicle %d: link lost (no heartbeat for %.1f s)", sys_id,
                        self.settings.link_timeout_s)
        for i in np.flatnonzero(~self._was_up & up):
            self._event(t_s, "link_regained", vehicle=self.ids[i])
        self._was_up = up

    def _check_velocity(self, snap: FleetSnapshot, commanded_ne_m_s: np.ndarray) -> None:
        if self.tracker is None:
            return
        reported = self.tel_vel_ned_m_s[:, :2]          # read by take_snapshot this tick
        tel_fresh = self.tel_age_s <= self.settings.telemetry_timeout_s
        valid = tel_fresh & (np.array(snap.source) == "mocap") & self.fusion.telemetry_ok
        reported = np.where(valid[:, None], reported, 0.0)   # only checked samples go on
        raised = self.monitor.update(reported, snap.vel_ned_m_s[:, :2], valid,
                                     self.params.tick_s, commanded_vel_ne_m_s=commanded_ne_m_s)
        for i in np.flatnonzero(raised):
            sys_id = self.ids[i]
            self.state.alarms.add(sys_id)
            self.executor.abandon(sys_id)
            self._event(self.state.t_s, "velocity_monitor_alarm", vehicle=sys_id,
                        reported_ne_m_s=reported[i].tolist(),
                        mocap_ne_m_s=snap.vel_ned_m_s[i, :2].tolist())
            log.error("vehicle %d: reported velocity %s disagrees with mocap %s: DRCA output "
                      "stopped, vehicle commanded to hold", sys_id, np.round(reported[i], 2),
                      np.round(snap.vel_ned_m_s[i, :2], 2))
            self._enqueue(i, "hold")

    def _event_limited(self, t_s: float, kind: str, **fields: object) -> None:
        """An event of a kind that can repeat every tick: at most one per kind and vehicle per
        EVENT_INTERVAL_S, with the number left out since the last one."""
        key = (kind, fields.get("vehicle"))
        last_t, skipped = self._limited.get(key, (-np.inf, 0))
        if t_s - last_t < EVENT_INTERVAL_S:
            self._limited[key] = (last_t, skipped + 1)
            return
        self._limited[key] = (t_s, 0)
        self._event(t_s, kind, **fields, suppressed=skipped)

    def _event(self, t_s: float, kind: str, **fields: object) -> None:
        if self.writer is not None:
            self.writer.event(t_s, kind, **fields)
        for sink in self.event_sinks:
            sink(t_s, kind, fields)

    def vehicle_views(self) -> list[dict[str, Any]]:
        """Per vehicle, what telemetry publishes: ``state`` and ``drca`` (docs/telemetry.md).

        Built from the last tick's frozen snapshot and command output; JSON-ready. Arrays are
        converted once for the whole fleet (telemetry calls this at 20 Hz for N vehicles).
        """
        snap, out = self.snapshot, self.last_output
        if snap is None or out is None:
            return []
        res = out.drca
        pos, vel, age, d_sep = (_rows(snap.pos_ned_m), _rows(snap.vel_ned_m_s),
                                _rows(snap.age_s), _rows(snap.d_sep_m))
        p_plus, p_minus, u_d, u = (_rows(res.p_plus), _rows(res.p_minus),
                                   _rows(out.u_d_ne_m_s2), _rows(res.u_ne_m_s2))
        dv_add, sp_vel, sp_acc = (_rows(out.dv_add_ned_m_s), _rows(out.setpoint_vel_ned_m_s),
                                  _rows(out.setpoint_acc_ned_m_s2))
        in_bound, conflict, collision = (np.asarray(res.in_bound, bool).tolist(),
                                         np.asarray(res.conflict, bool).tolist(),
                                         np.asarray(res.collision, bool).tolist())
        modes = [res_mode(m) for m in res.mode]
        t_s, gamma_m = self.state.t_s, self.params.gamma_m
        views = []
        for i, link in enumerate(self.links):
            sys_id = link.sys_id
            link_state = ("lost" if sys_id in self.state.lost else
                          "up" if self.link_up[i] else "down")
            views.append({
                "id": sys_id,
                "state": {
                    "t_s": t_s, "pos_ned_m": pos[i], "vel_ned_m_s": vel[i],
                    "source": snap.source[i], "age_s": age[i], "mode": modes[i],
                    "armed": link.telemetry.armed, "link": link_state,
                    "alarm": sys_id in self.state.alarms,
                },
                "drca": {
                    "t_s": t_s, "in_bound": in_bound[i], "conflict": conflict[i],
                    "collision": collision[i], "mode": modes[i], "p_plus": p_plus[i],
                    "p_minus": p_minus[i], "u_d_ne_m_s2": u_d[i], "u_ne_m_s2": u[i],
                    "dv_add_ned_m_s": dv_add[i], "setpoint_vel_ned_m_s": sp_vel[i],
                    "setpoint_acc_ned_m_s2": sp_acc[i], "d_sep_m": d_sep[i],
                    "gamma_m": gamma_m,
                },
            })
        return views

    def _enqueue(self, index: int, action: str) -> None:
        try:
            self.commands.put_nowait((index, action))
        except asyncio.QueueFull:
            log.warning("command queue full: dropped %s for vehicle %d", action, self.ids[index])

    # ---- tasks ---------------------------------------------------------------------------
    async def run_loop(self, t0_s: float) -> None:
        """Tick on a monotonic deadline until the run is done (or cancelled)."""
        period = self.params.tick_s
        k = 0
        while True:
            deadline = t0_s + k * period
            await self.clock.sleep_until(deadline)
            start = self.clock.now_s()
            mocap_rx = self.tracker.last_rx_s if self.tracker is not None else np.nan
            try:
                self.tick(k * period)
            except Exception as exc:   # the loop outlives any bug or input it did not foresee
                self.rejected["tick_errors"] += 1
                log.exception("tick at %.2f s failed; every vehicle is sent a hold", k * period)
                self._event_limited(k * period, "tick_failed",
                                    error=f"{type(exc).__name__}: {exc}")
                self._hold_everyone()
            self.stats.ticks += 1
            self.stats.timing.append((deadline, start, self.sent_s, mocap_rx))
            elapsed = self.clock.now_s() - start
            self.stats.max_tick_s = max(self.stats.max_tick_s, elapsed)
            behind = int((self.clock.now_s() - t0_s) / period) - k
            if behind >= 1:
                self.stats.overruns += behind
                k += behind
            k += 1

    async def run_commands(self) -> None:
        """Carry out mission actions through MAVLink, in order; a refusal fails the mission."""
        while True:
            index, action = await self.commands.get()
            link = self.links[index]
            try:
                if action == "arm" and not link.telemetry.armed:
                    await link.set_offboard()
                    await link.arm(True)
                elif action == "disarm":
                    await link.arm(False)
                elif action == "hold":
                    await link.set_hold()
            except GcsError as exc:
                self._event(self.state.t_s, "command_failed", vehicle=link.sys_id,
                            action=action, error=str(exc))
                if link.sys_id not in self.state.lost | self.state.alarms:
                    self.state.failure = str(exc)
                    self.state.done.set()
