"""The ground-station daemon: mocap and MAVLink in, DRCA at 50 Hz, setpoints out (docs/daemon.md).

Per tick, from one frozen snapshot (gcs.core.fleet_state): mission executor -> v_d -> command
path (u_d -> DRCA -> setpoint) -> SET_POSITION_TARGET_LOCAL_NED to every vehicle that can use it.
The loop runs on a monotonic deadline; an overrun skips ticks (counted), it never queues them.
Mission commands (takeoff, hold, disarm) go through the vehicle's autopilot adapter
(gcs.io.mavlink.autopilots) with acknowledgement, one task per vehicle, so a slow vehicle never
stalls the loop or the others. Positions are converted into the fleet frame (gcs.io.geo); takeoff
and touchdown are judged by the autopilot's landed_state where it reports one; what the autopilot
does on its own (a disarm, a mode change, a failsafe, its status texts) is watched and logged.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, cast

import numpy as np

from gcs.clock import Clock
from gcs.control.controller import Controller
from gcs.control.fleet import FleetController
from gcs.control.tick import Snapshot, TickOutput
from gcs.core.command import CommandOutput, DrcaStep
from gcs.core.drca import MODE_NAMES
from gcs.core.estimation import VelocityBias
from gcs.core.fleet_state import FleetSnapshot, StateFusion, airborne
from gcs.core.monitor import VelocityMonitor
from gcs.core.params import DrcaParams
from gcs.errors import GcsError
from gcs.io import geo
from gcs.io.mavlink.autopilots import IN_AIR, ON_GROUND
from gcs.io.mavlink.link import VehicleLink
from gcs.io.mavlink.setpoints import SetpointSender
from gcs.io.mavlink.telemetry_table import NO_LANDED_STATE, TelemetryTable
from gcs.io.mavlink.tlog import TlogWriter
from gcs.io.mocap import MocapTracker
from gcs.io.shard import ShardLink
from gcs.kernels import (
    bias_numba,
    drca_step_for,
    executor_kernels_for,
    frames_numba,
    fusion_numba,
    run_path_for,
)
from gcs.log.background import BackgroundFlightLog
from gcs.log.flightlog import FlightLogWriter
from gcs.log.records import tick_record
from gcs.mission.model import Mission
from gcs.settings import Settings

log = logging.getLogger(__name__)

#: Ticks of timing kept for the latency percentiles (10 minutes at 50 Hz).
TIMING_WINDOW_TICKS = 30_000

#: Rate limit of events that can repeat every tick (setpoint_refused, send_failed, ...) [s].
EVENT_INTERVAL_S = 1.0
#: A vehicle whose applied velocity bias is larger than this gets a ``velocity_bias`` event
#: (rate-limited): its estimate's velocity is that far off its own position's [m/s].
VELOCITY_BIAS_EVENT_M_S = 0.2

#: Below this height and vertical speed a vehicle counts as on the ground [m], [m/s] (only for
#: autopilots that report no landed_state).
GROUND_ALT_M, GROUND_VD_M_S = 0.08, 0.2
#: A landed_state older than this is not used (the height rule is) [s].
LANDED_STATE_FRESH_S = 2.0
#: Status texts at or above this severity (lower number) also go to the console.
STATUSTEXT_CONSOLE_SEVERITY = 4   # MAV_SEVERITY_WARNING


def _rows(arr: np.ndarray) -> list[Any]:
    """(N, ...) array -> N Python values or nested lists, NaN/inf as None (JSON-ready)."""
    arr = np.asarray(arr, dtype=float)
    finite = np.isfinite(arr)
    if finite.all():
        return cast(list[Any], arr.tolist())
    values = arr.astype(object)
    values[~finite] = None
    return cast(list[Any], values.tolist())


def _autopilot_view(link: VehicleLink) -> dict[str, Any]:
    """What the autopilot itself says (docs/telemetry.md): flight mode name, battery, last
    STATUSTEXT. NaN (not reported) becomes None."""
    t = link.telemetry
    last = t.statustext[-1] if t.statustext else None
    return {"autopilot_mode": link.autopilot.mode_name(t.custom_mode)
            if math.isfinite(t.heartbeat_t_s) else None,
            "battery_voltage_v": t.battery_voltage_v if math.isfinite(t.battery_voltage_v)
            else None,
            "battery_remaining_pct": t.battery_remaining_pct
            if math.isfinite(t.battery_remaining_pct) else None,
            "statustext": None if last is None else {"severity": last[0], "text": last[1]}}


def res_mode(mode: int) -> str:
    return MODE_NAMES[int(mode)]


class TimingRing:
    """The last ``size`` ticks' (deadline, start, setpoints sent, newest mocap arrival) [s; loop
    clock], in one array allocated and filled (NaN) when the loop is made.

    Its memory is taken once, whatever the tick rate: a deque of tuples grew by about 180 bytes
    a tick (a tuple and three floats) until it held ``size``, 5.5 MB at 30,000 ticks, and a loop
    that skips ticks fills it long after start (bench/soak.py counted it as growth).
    """

    COLUMNS = 5

    def __init__(self, size: int) -> None:
        self._rows = np.full((size, self.COLUMNS), np.nan)
        self._next = 0
        self._count = 0

    def __len__(self) -> int:
        return self._count

    def append(self, row: tuple[float, float, float, float, float]) -> None:
        """Keep one tick's times (the oldest is overwritten once full)."""
        self._rows[self._next] = row
        self._next = (self._next + 1) % len(self._rows)
        self._count = min(self._count + 1, len(self._rows))

    def clear(self) -> None:
        self._next = self._count = 0

    def array(self) -> np.ndarray:
        """(n, 5) copy of the ticks kept, oldest first."""
        if self._count < len(self._rows):
            return self._rows[:self._count].copy()
        return np.roll(self._rows, -self._next, axis=0)


@dataclass
class LoopStats:
    ticks: int = 0
    overruns: int = 0
    """Ticks skipped because the loop fell behind its deadline."""
    max_tick_s: float = 0.0
    timing: TimingRing = field(default_factory=lambda: TimingRing(TIMING_WINDOW_TICKS))
    """Per tick of the last TIMING_WINDOW_TICKS: (deadline, start, setpoints sent, newest mocap
    arrival) [s; loop clock], and how long its :meth:`ControlLoop.prepare` took when it ran
    before the tick started (on mocap ticks, when the window opened; NaN when the tick ran it)
    [s]. A ring buffer: a daemon that runs for days keeps 10 minutes."""

    def latency_ms(self) -> dict[str, float | None]:
        """Medians and p99s of jitter, tick compute, mocap arrival -> setpoints out, and the
        preparation before the frame (``prepare``: over the ticks that had one)."""
        if not self.timing:
            return {}
        t = self.timing.array()
        out: dict[str, float | None] = {}
        for name, values in (("jitter", t[:, 1] - t[:, 0]), ("tick", t[:, 2] - t[:, 1]),
                             ("mocap_to_setpoint", t[:, 2] - t[:, 3]), ("prepare", t[:, 4])):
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
    autopilot_failures: set[int] = field(default_factory=set)
    """Vehicles whose autopilot disarmed, changed mode or failed safe on its own."""
    completed: bool = False
    t_s: float = 0.0


class ControlLoop:
    """The 50 Hz loop and its mission-command worker, for one mission on N vehicles."""

    def __init__(self, settings: Settings, params: DrcaParams, mission: Mission | None,
                 links: list[VehicleLink], tracker: MocapTracker | None, clock: Clock,
                 writer: FlightLogWriter | BackgroundFlightLog | None,
                 tlog: TlogWriter | None = None, drca_step: DrcaStep | None = None,
                 controller: FleetController | None = None) -> None:
        self.settings, self.params, self.mission = settings, params, mission
        self.links, self.tracker, self.clock, self.writer = links, tracker, clock, writer
        self.tlog = tlog
        n = len(links)
        self.ids = [link.sys_id for link in links]
        self.telemetry = TelemetryTable.bind([link.telemetry for link in links])
        """Every link's heartbeat, position, velocity, landed state, mode and status-text
        count, one row each (the links' receive handlers write it; the snapshot and the
        autopilot watch read it as arrays)."""
        self._link_timeout_s = np.array([link.link_timeout_s for link in links], float)
        self.sender = SetpointSender(links, now_s=self.clock.now_s)
        """The tick's velocity setpoints, all in one compiled call."""
        self._every_row = np.arange(len(links))
        if controller is None:
            assert mission is not None
            controller = Controller(mission, params, command_path=settings.command_path,
                                    drca_step=drca_step or drca_step_for(params),
                                    executor_kernels=executor_kernels_for(params),
                                    run_path=run_path_for(params))
        self.controller = controller
        """The per-tick logic shared with the lockstep simulation (gcs/control); the DRCA
        kernel is compiled now, not in a tick (the fusion's and the setpoint encoder's were,
        before the links opened: gcs.kernels.warm_up_tick). ``serve`` passes its fleet
        controller over every configured vehicle (``Controller`` is that class with one
        mission's run)."""
        self.metrics = self.controller.metrics
        # the tick's compiled kernels where DRCA's is (``drca.kernel``), else their references
        fusion: type[StateFusion] = StateFusion
        frames: Any = geo
        bias: type[VelocityBias] = VelocityBias
        if params.kernel == "numba":
            fusion, frames = fusion_numba.CompiledStateFusion, frames_numba
            bias = bias_numba.CompiledVelocityBias
        self.fusion = fusion(n, params.d_sep_m, telemetry_error_m=settings.fleet.telemetry_error_m)
        """Which state each vehicle flies on (gcs.core.fleet_state); compiled with the DRCA
        kernel (``drca.kernel``, gcs/kernels/fusion_numba.py)."""
        self._to_fleet, self._into_vehicles = frames.to_fleet, frames.into_vehicles
        """The vehicles' frames <-> the fleet frame (gcs.io.geo), compiled with the DRCA kernel
        (gcs/kernels/frames_numba.py)."""
        self.monitor = VelocityMonitor(n)
        self.stats = LoopStats()
        self.state = RunState()
        self.commands: asyncio.Queue[tuple[int, str, float]] = asyncio.Queue(maxsize=256)
        self._vehicle_queues = [asyncio.Queue[tuple[str, float]]() for _ in range(n)]
        self._busy = np.zeros(n, bool)
        """(N,) a mission action is being carried out for the vehicle."""
        self.frame_off_ne_m = np.zeros((n, 2))
        self.frame_rot_ne = np.tile(np.eye(2), (n, 1, 1))
        """Each vehicle's frame -> fleet frame (gcs.io.geo.VehicleFrame), set before arming."""
        self.frame_ground_d_m = np.zeros(n)
        """(N,) each vehicle's local down when it stood on the ground before arming [m]."""
        self.frames_identity = True
        self.frame_known = np.ones(n, bool)
        """(N,) the vehicle's frame -> fleet frame is set: until then its own telemetry is not
        used (positions in its own frame would put it elsewhere; the service connects vehicles
        one by one)."""
        self.taking_off: set[int] = set()
        """Vehicles climbing on their autopilot's takeoff command: no setpoints until IN_AIR."""
        self.flying: set[int] = set()
        """Vehicles the mission has armed and flies in offboard: a disarm or another mode is
        unexpected until the mission lands them or the daemon commands a hold/land."""
        self._seen_armed = np.zeros(n, bool)
        self._seen_custom_mode = np.full(n, -1, np.int64)
        self._seen_arming_changes = np.zeros(n, np.int64)
        """(N,) armed, custom_mode and the count of arming changes as last watched (mode -1:
        no heartbeat yet)."""
        self._seen_texts = np.zeros(n, np.int64)
        self._arming_changes_when_flying: dict[int, int] = {}
        """sys_id -> its count of arming changes when it became flying (:meth:`_start_flying`)."""
        self._last_tick_t_s = 0.0
        self._prepared_t_s = np.nan
        """The tick :meth:`prepare` last ran for, until it runs [s; mission clock]; NaN: none."""
        self._tel_pos_ned_m, self._tel_vel_ned_m_s = np.full((n, 3), np.nan), np.full((n, 3),
                                                                                    np.nan)
        self._tel_t_s = np.full(n, -np.inf)
        self._prepare_s = np.nan
        """How long the last :meth:`prepare` before a frame took [s; loop clock]."""
        self._landed = np.full(n, NO_LANDED_STATE)
        """(N,) fresh landed_state per vehicle, -1 when none (as of the last snapshot)."""
        self.on_ground = np.ones(n, bool)
        """(N,) as of the last tick: landed_state ON_GROUND, or the height rule without one."""
        self.phase: tuple[str, ...] = ("ground",) * n
        """Each vehicle's mission phase as of the last tick (progress display)."""
        self._was_up = np.ones(n, bool)
        self.link_up = np.zeros(n, bool)
        """(N,) heartbeat within link_timeout_s, as of the last snapshot."""
        self.tel_vel_ned_m_s = np.full((n, 3), np.nan)
        """(N, 3) each vehicle's own reported velocity, as of the last snapshot [m/s; NED]."""
        self.tel_age_s = np.full(n, np.inf)
        """(N,) age of each vehicle's last LOCAL_POSITION_NED, as of the last snapshot [s]."""
        tau_s = settings.fleet.velocity_bias_tau_s
        self.velocity_bias = bias(n, tau_s=tau_s) if tau_s > 0 else None
        """Each vehicle's reported velocity against the rate of its own reported position
        (``fleet.velocity_bias_tau_s``): DRCA flies on reported + bias, the setpoints go out in
        the autopilot's own terms, setpoint - bias (gcs.core.estimation.VelocityBias; compiled
        with the DRCA kernel, gcs/kernels/bias_numba.py)."""
        self.snapshot: FleetSnapshot | None = None
        self.last_output: CommandOutput | None = None
        self.event_sinks: list[Callable[[float, str, dict[str, object]], None]] = []
        """Called with (t_s, kind, fields) for every event, after the flight log."""
        self.sent_s = np.nan
        """When this tick's last setpoint left [s; loop clock]."""
        self.landing: set[int] = set()
        """Vehicles landing on their own (MAV_CMD_NAV_LAND): no more setpoints."""
        self.rejected = {"setpoints": 0, "send_errors": 0, "tick_errors": 0}
        """Counts of what the loop refused or survived (the summary's ``rejected``)."""
        self._limited: dict[tuple[str, object], tuple[float, int]] = {}
        self._cooperating = np.zeros(n, bool)
        """(N,) as of the last tick: flown on DRCA setpoints (what the shards are told)."""
        self._vel_des_ned_m_s = np.zeros((n, 3))
        """(N, 3) as of the last tick: the velocity each vehicle was to fly (v_d, likewise)."""
        self.shard: ShardLink | None = None
        """Sharded (``[shard]``): our states out and the other shards' vehicles in, at each
        tick (gcs.io.shard); set by the app once its Zenoh session is open."""

    @property
    def hold_all(self) -> bool:
        """Shutdown: the mission stops and every vehicle is commanded to hold still."""
        return self.controller.hold_all

    @hold_all.setter
    def hold_all(self, value: bool) -> None:
        self.controller.hold_all = value

    @property
    def max_speed_m_s(self) -> float:
        return self.controller.max_speed_m_s

    def start(self) -> None:
        """The mission flies from the next tick (every vehicle is armed and ready)."""
        assert isinstance(self.controller, Controller), "a mission's loop starts; a service's runs"
        self.state.started = True
        self.controller.start()

    # ---- snapshot ------------------------------------------------------------------------
    def take_snapshot(self) -> FleetSnapshot:
        """The fleet's state now: the vehicles' telemetry taken as it is, fused with mocap."""
        self._take_telemetry(self.clock.now_s())
        return self._fuse()

    def _take_telemetry(self, now_s: float) -> None:
        """The telemetry table as of ``now_s``, in the fleet frame: link_up, the landed states,
        the reported states (with their velocity bias) that :meth:`_fuse` reads. Copies: the
        table's rows change as telemetry arrives."""
        tel = self.telemetry
        self.link_up = now_s - tel.heartbeat_t_s <= self._link_timeout_s  # VehicleLink.link_up
        if self.frames_identity:
            tel_pos, self.tel_vel_ned_m_s = tel.pos_ned_m.copy(), tel.vel_ned_m_s.copy()
        else:
            tel_pos, self.tel_vel_ned_m_s = self._to_fleet(
                self.frame_off_ne_m, self.frame_rot_ne, self.frame_ground_d_m, tel.pos_ned_m,
                tel.vel_ned_m_s)
        tel_vel = self.tel_vel_ned_m_s
        if self.velocity_bias is not None:
            bias = self.velocity_bias.update(tel.position_boot_s, tel_pos[:, :2], tel_vel[:, :2])
            tel_vel = tel_vel.copy()
            tel_vel[:, :2] += bias
        self._tel_pos_ned_m, self._tel_vel_ned_m_s = tel_pos, tel_vel
        self._tel_t_s = np.where(self.frame_known, tel.position_t_s, -np.inf)
        """(N,) when each taken position was measured [s; loop clock]; -inf: not usable."""
        self._landed = np.where(now_s - tel.landed_state_t_s <= LANDED_STATE_FRESH_S,
                                tel.landed_state, NO_LANDED_STATE)

    def _fuse(self) -> FleetSnapshot:
        """The snapshot of the telemetry last taken and the mocap tracker's state now."""
        now = self.clock.now_s()
        n = len(self.links)
        if self.tracker is not None:
            m_pos, m_vel = self.tracker.filter.pos_m, self.tracker.filter.vel_m_s
            m_age = self.tracker.age_s()
        else:
            m_pos, m_vel, m_age = np.zeros((n, 3)), np.zeros((n, 3)), np.full(n, np.inf)
        self.tel_age_s = now - self._tel_t_s
        snap = self.fusion.fuse(
            now, mocap_pos=m_pos, mocap_vel=m_vel, mocap_age_s=m_age,   # read, not kept
            mocap_timeout_s=self.settings.mocap.timeout_s,
            tel_pos=self._tel_pos_ned_m, tel_vel=self._tel_vel_ned_m_s,
            tel_age_s=self.tel_age_s, tel_timeout_s=self.settings.telemetry_timeout_s,
            link_up=self.link_up)
        self.snapshot = snap
        return snap

    def all_states_known(self) -> bool:
        return bool(self.take_snapshot().fresh.all())

    def ground_now(self, pos: np.ndarray, vel: np.ndarray) -> np.ndarray:
        """(N,) on the ground: landed_state ON_GROUND where the autopilot reports a fresh one
        (PX4 and ArduPilot do, 1-5 s after touchdown), else the height rule."""
        height_rule = (-pos[:, 2] < GROUND_ALT_M) & (np.abs(vel[:, 2]) < GROUND_VD_M_S)
        reported = (self._landed > 0)
        ground: np.ndarray = np.where(reported, self._landed == ON_GROUND, height_rule)
        return ground

    # ---- one tick ------------------------------------------------------------------------
    def prepare(self, t_s: float) -> None:
        """The part of tick ``t_s`` that no mocap frame changes: the telemetry taken
        (:meth:`_take_telemetry`), a stall, the links and the autopilots watched. On mocap
        ticks it runs when the tick's window opens, before the frame is waited for, so that
        the frame's callback runs only what the frame changes (docs/daemon.md); otherwise
        :meth:`tick` runs it first. Running it again for the same tick is harmless: the
        watches report changes, once each."""
        self._take_telemetry(self.clock.now_s())
        gap_s = t_s - self._last_tick_t_s
        if gap_s > self.params.tick_s * 1.5:    # first: a stall is the cause of the failsafe
            self._watch_setpoint_gap(t_s, gap_s)     # it brings
        else:                           # after a stall the heartbeats it missed wait unread in
            self._watch_links(t_s)      # the socket: links are judged on the next tick
        self._watch_autopilots(t_s)
        self._prepared_t_s = t_s

    def tick(self, t_s: float) -> None:
        if self._prepared_t_s != t_s:
            self.prepare(t_s)
        self._prepared_t_s = np.nan
        self._last_tick_t_s = t_s
        snap = self._fuse()
        pos, vel, known = self.controller.sanitize(snap.pos_ned_m, snap.vel_ned_m_s)
        on_ground = self.on_ground = self.ground_now(pos, vel)
        self._check_airborne(pos)
        obstacles = (None if self.shard is None else
                     self.shard.exchange(self.ids, snap, self._cooperating,
                                         self._vel_des_ned_m_s))
        tick = self.controller.step(Snapshot(
            t_s, pos, vel, on_ground, fresh=snap.fresh & self.link_up, d_sep_m=snap.d_sep_m,
            excluded=self._excluded(), obstacles=obstacles, known=known))
        out = self.last_output = tick.command
        self.sent_s = self._send_setpoints(tick)
        # what does not change this tick's setpoints comes after them: an alarm or a refusal
        # acts from the next tick on (the excluded set is taken before the step)
        for index, action in tick.actions:
            self._enqueue(index, action)
        self._check_done()
        self._check_velocity(snap, out.setpoint_vel_ned_m_s[:, :2])
        for i in np.flatnonzero(self.fusion.telemetry_refused).tolist():
            self._event_limited(t_s, "telemetry_refused", vehicle=self.ids[i],
                                reason="non-finite, outside the volume, too fast, or too far "
                                       "from the fused position (another frame?)")
        if self.velocity_bias is not None:
            applied = self.velocity_bias.applied_ne_m_s
            for i in np.flatnonzero(np.hypot(applied[:, 0], applied[:, 1])
                                    > VELOCITY_BIAS_EVENT_M_S).tolist():
                self._event_limited(t_s, "velocity_bias", vehicle=self.ids[i],
                                    applied_ne_m_s=np.round(applied[i], 3).tolist())
        self._cooperating = tick.send & tick.sane & self.controller.active
        self._vel_des_ned_m_s = out.vel_des_ned_m_s
        if self.shard is not None and obstacles is not None:
            self.shard.observe(tick.pos_ned_m, tick.present, obstacles,
                               airborne(obstacles.pos_ned_m))
        if tick.phase != self.phase:
            for i in (k for k, (a, b) in enumerate(zip(self.phase, tick.phase, strict=True))
                      if a != b):
                log.info("t %.2f s: vehicle %d: %s -> %s", t_s, self.ids[i], self.phase[i],
                         tick.phase[i])
            self.phase = tick.phase
        self.state.t_s = t_s
        if self.writer is not None:
            rec = tick_record(out, tick.pos_ned_m, tick.vel_ned_m_s, tick.present, tick.phase)
            rec["source"], rec["age_s"] = list(snap.source), snap.age_s
            self.writer.tick(t_s, rec)
        for kind, fields in tick.events + self.controller.account(tick):
            self._event(t_s, kind, **fields)
        if self.tlog is not None:
            self.tlog.flush_if_due()     # after the setpoints are out, in the tick's slack

    def _check_done(self) -> None:
        """The run is done when the mission is, and (completed) every action was carried out."""
        outcome = self.controller.outcome
        if not outcome.done or self.state.done.is_set():
            return
        idle = not self._busy.any() and self.commands.empty() \
            and all(q.empty() for q in self._vehicle_queues)
        if outcome.failure is None and not idle:
            return                  # e.g. the last disarm is still waiting for ON_GROUND
        self.state.completed = outcome.completed and not self.state.lost \
            and not self.state.alarms and not self.state.autopilot_failures
        self.state.failure = self.state.failure or outcome.failure
        self.state.done.set()

    def _excluded(self) -> np.ndarray:
        """(N,) vehicles that get no setpoints: lost, alarmed, failed, landing or taking off
        on their own autopilot's command."""
        excluded = (self.state.lost | self.state.alarms | self.landing | self.taking_off
                    | self.state.autopilot_failures)
        return np.isin(self.ids, list(excluded)) if excluded else np.zeros(len(self.ids), bool)

    def _send_setpoints(self, tick: TickOutput) -> float:
        """This tick's setpoints to the vehicles it may command; when the last one left [s;
        loop clock]."""
        out, usable, sane = tick.command, tick.send, tick.sane
        all_sane = bool(sane.all())
        if not all_sane:
            for i in np.flatnonzero(usable & ~sane).tolist():
                self.rejected["setpoints"] += 1
                self._event_limited(self.state.t_s, "setpoint_refused", vehicle=self.ids[i],
                                    reason="non-finite or absurd: zero-velocity hold sent")
        every = bool(usable.all())         # the usual tick: every vehicle is sent one
        rows = self._every_row if every else np.flatnonzero(usable)
        errors: list[tuple[int, Exception]] = []
        if out.path == "velocity":          # an insane row holds: a zero velocity
            vel = self._in_vehicle_frames(self._in_estimates(out.setpoint_vel_ned_m_s))
            batch = (vel if every and all_sane     # else: each insane row a zero velocity
                     else np.where(sane[rows, None], vel[rows], 0.0))
            errors = [(int(rows[k]), exc) for k, exc in self.sender.send(rows, batch)]
            sent_s = self.sender.sent_s
        else:
            acc, vel = self._in_vehicle_frames(out.setpoint_acc_ned_m_s2), out.setpoint_vel_ned_m_s
            for i in rows.tolist():
                try:
                    if sane[i]:
                        self.links[i].send_accel(acc[i, :2], vel[i, 2])
                    else:
                        self.links[i].send_velocity(np.zeros(3))
                except Exception as exc:   # one vehicle's link never stops the others' setpoints
                    errors.append((i, exc))
            sent_s = self.clock.now_s()
        for row, error in errors:
            self.rejected["send_errors"] += 1
            self._event_limited(self.state.t_s, "send_failed", vehicle=self.ids[row],
                                error=f"{type(error).__name__}: {error}")
        return sent_s

    def _in_estimates(self, vel_ned_m_s: np.ndarray) -> np.ndarray:
        """(N, 3) fleet velocities -> what each autopilot must be asked for to fly them: less
        its velocity bias (its estimate's velocity is the reported one)."""
        if self.velocity_bias is None:
            return vel_ned_m_s
        own = vel_ned_m_s.copy()
        own[:, :2] -= self.velocity_bias.applied_ne_m_s
        return own

    def _in_vehicle_frames(self, fleet_ned: np.ndarray) -> np.ndarray:
        """(N, 3) vectors in the fleet frame -> each in its vehicle's own (rotation only)."""
        if self.frames_identity:
            return fleet_ned
        return cast(np.ndarray, self._into_vehicles(self.frame_rot_ne, fleet_ned))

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
            self.flying.discard(sys_id)   # abandoned: what its autopilot does next is its own
            self.controller.abandon(sys_id, "link lost")
            self._event(t_s, "link_lost", vehicle=sys_id)
            log.warning("vehicle %d: link lost (no heartbeat for %.1f s)", sys_id,
                        self.settings.link_timeout_s)
        for i in np.flatnonzero(~self._was_up & up):
            self._event(t_s, "link_regained", vehicle=self.ids[i])
        self._was_up = up

    def _check_airborne(self, pos: np.ndarray) -> None:
        """A vehicle on its autopilot's takeoff gets setpoints again once it is IN_AIR (or,
        without landed_state, above 80 % of its takeoff altitude)."""
        for sys_id in list(self.taking_off):
            i = self.ids.index(sys_id)
            cmd = self.controller.current_commands[i]
            alt_m = getattr(cmd, "alt_m", None)
            if self._landed[i] == IN_AIR or (self._landed[i] <= 0 and alt_m is not None
                                             and -pos[i, 2] >= 0.8 * alt_m):
                self.taking_off.discard(sys_id)
                self._event(self.state.t_s, "airborne", vehicle=sys_id,
                            alt_m=round(float(-pos[i, 2]), 3))

    def _watch_autopilots(self, t_s: float) -> None:
        """Status texts become events; a disarm or a mode change the mission did not command,
        while it flies the vehicle, fails that vehicle (the run stops, the others hold)."""
        tab = self.telemetry
        heard = tab.heartbeat_t_s > -np.inf
        armed = tab.armed
        texts = tab.statustext_count != self._seen_texts
        moved = heard & ((armed != self._seen_armed) | (tab.custom_mode != self._seen_custom_mode)
                         | (tab.arming_changes != self._seen_arming_changes))
        for i in np.flatnonzero(texts | moved).tolist():      # the others have nothing new
            link, sys_id = self.links[i], self.ids[i]
            tel = link.telemetry
            new = tel.statustext_count - int(self._seen_texts[i])
            if new:
                self._seen_texts[i] = tel.statustext_count
                for severity, text in tel.statustext[-min(new, len(tel.statustext)):]:
                    self._event(t_s, "statustext", vehicle=sys_id, severity=severity, text=text)
                    if severity <= STATUSTEXT_CONSOLE_SEVERITY:
                        log.warning("vehicle %d says: %s", sys_id, text)
                    if "failsafe" in text.lower() and sys_id in self.flying:
                        self._autopilot_failed(t_s, i, "failsafe", f"failsafe: {text!r}")
            if not moved[i]:
                continue
            was_armed, was_mode = bool(self._seen_armed[i]), int(self._seen_custom_mode[i])
            seen = (bool(armed[i]), int(tab.custom_mode[i]))
            changes = int(tab.arming_changes[i] - self._seen_arming_changes[i])
            changes += (changes % 2) != (was_armed != seen[0])   # at least the flag's change
            self._seen_armed[i], self._seen_custom_mode[i] = seen
            self._seen_arming_changes[i] = tab.arming_changes[i]
            ap = link.autopilot
            if was_mode != -1 and seen[1] != was_mode:
                self._event(t_s, "mode_changed", vehicle=sys_id, mode=ap.mode_name(seen[1]),
                            previous=ap.mode_name(was_mode))
            if was_mode != -1:
                # every change since the last watch, in order: a disarm and the next arming
                # can both arrive between two ticks (touch and go on a loaded machine)
                for k in range(changes - 1, -1, -1):
                    now_armed = seen[0] == (k % 2 == 0)
                    self._event(t_s, "armed" if now_armed else "disarmed", vehicle=sys_id)
            if sys_id not in self.flying or self.hold_all:
                continue
            # transitions only: a heartbeat sent between the mode switch and the arming (PX4
            # reports them up to 1 s late) is neither a disarm nor a mode change; a disarm
            # and a re-arm between two watches are the mission's (only a takeoff re-arms)
            # every way into flying is _start_flying; without its record (a bug) any disarm
            # counts: failing a disarmed vehicle is the safe side, a KeyError here is not
            since = self._arming_changes_when_flying.get(sys_id, -1)
            if not tel.armed and int(tab.arming_changes[i]) > since:
                self._autopilot_failed(t_s, i, "unexpected_disarm",
                                       "disarmed by its autopilot while flying the mission")
            elif ap.in_offboard(was_mode) and not ap.in_offboard(tel.custom_mode):
                self._autopilot_failed(t_s, i, "unexpected_mode",
                                       f"left {ap.offboard_mode_name} for "
                                       f"{ap.mode_name(tel.custom_mode)} on its own")

    def _start_flying(self, index: int) -> None:
        """Vehicle ``index`` flies for the daemon (a takeoff's arming was accepted, or it
        rejoined in the air): from now on a disarm is its autopilot's. Every vehicle becomes
        flying here. Only the arming changes from now count: the landing's disarm may reach
        the watch only now (PX4 acknowledges a command before its heartbeat shows it, and a
        loaded loop may not look in between)."""
        sys_id = self.ids[index]
        self._arming_changes_when_flying[sys_id] = int(self.telemetry.arming_changes[index])
        self.flying.add(sys_id)

    def _watch_setpoint_gap(self, t_s: float, gap_s: float) -> None:
        """The loop itself stalled (a frozen process, a starved core) for longer than a flying
        vehicle's offboard-loss timeout: its autopilot's failsafe has taken over, possibly for
        less than a heartbeat period (PX4 returns to OFFBOARD when setpoints come back), so the
        daemon says so itself and fails that vehicle."""
        if not self.flying or self.hold_all:
            return
        for i, link in enumerate(self.links):
            loss_s = link.autopilot.setpoint_loss_s
            if link.sys_id in self.flying and gap_s > loss_s:
                self._autopilot_failed(
                    t_s, i, "setpoint_gap",
                    f"no setpoints for {gap_s:.2f} s (the daemon stalled), longer than its "
                    f"{link.autopilot.name} offboard-loss timeout {loss_s:g} s: its own "
                    f"failsafe took over")

    def _autopilot_failed(self, t_s: float, i: int, kind: str, what: str) -> None:
        sys_id = self.ids[i]
        self.flying.discard(sys_id)
        self.state.autopilot_failures.add(sys_id)
        self.controller.abandon(sys_id, kind)
        message = f"vehicle {sys_id}: {what}"
        self._event(t_s, kind, vehicle=sys_id, error=message)
        log.error("%s: its part of the mission failed, the others hold", message)
        if not self.state.done.is_set():
            self.state.failure = message
            self.state.done.set()

    def _check_velocity(self, snap: FleetSnapshot, commanded_ne_m_s: np.ndarray) -> None:
        if self.tracker is None:
            return
        reported = self.tel_vel_ned_m_s[:, :2]          # read by take_snapshot this tick
        tel_fresh = self.tel_age_s <= self.settings.telemetry_timeout_s
        valid = tel_fresh & (np.array(snap.source) == "mocap") & self.fusion.telemetry_ok
        reported = np.where(valid[:, None], reported, 0.0)   # only checked samples go on
        # what the vehicle may have changed between the two measurements (a late mocap frame)
        apart_s = np.maximum(self.tracker.measurement_age_s(), self.tel_age_s)
        slack = self.params.u_max_m_s2 * np.where(valid, apart_s, 0.0)
        raised = self.monitor.update(reported, snap.vel_ned_m_s[:, :2], valid,
                                     self.params.tick_s, commanded_vel_ne_m_s=commanded_ne_m_s,
                                     slack_m_s=slack)
        for i in np.flatnonzero(raised).tolist():
            sys_id = self.ids[i]
            self.state.alarms.add(sys_id)
            self.controller.abandon(sys_id, "velocity monitor alarm")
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

    def _event(self, t_s: float, kind: str, **fields: Any) -> None:
        if self.writer is not None:
            if kind == "statustext":      # a foxglove.Log line in the vehicle's own name
                self.writer.statustext(t_s, int(fields["vehicle"]), fields.get("severity"),
                                       str(fields["text"]))
            else:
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
                    "alarm": sys_id in self.state.alarms, **_autopilot_view(link),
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
        alt_m, sys_id, ap = 0.0, self.ids[index], self.links[index].autopilot
        if action == "takeoff":
            cmd = self.controller.current_commands[index]
            alt_m = float(getattr(cmd, "alt_m", 1.0))
            self.landing.discard(sys_id)
            if ap.takeoff_by_command:
                self.taking_off.add(sys_id)
        elif action == "land":
            self.flying.discard(sys_id)
            if ap.land_by_command:
                self.landing.add(sys_id)
        try:
            self.commands.put_nowait((index, action, alt_m))
        except asyncio.QueueFull:
            log.warning("command queue full: dropped %s for vehicle %d", action, self.ids[index])

    # ---- tasks ---------------------------------------------------------------------------
    async def run_loop(self, t0_s: float) -> None:
        """Tick on a monotonic deadline until the run is done (or cancelled).

        Tick k is due at t0_s + k period. On the clock it starts at its deadline; on mocap
        (``gcs.tick_source``) at the first frame that updates a body within half a period
        either side of it, or at the window's end if none comes. A frame's tick runs inside
        the frame's own datagram callback, so the setpoints leave a tick's compute after the
        measurement arrived, not after the rest of the event loop's ready callbacks (at 100
        vehicles, up to a hundred telemetry datagrams). Either way the tick's time is k period
        and a late start skips the deadlines it missed (counted as overruns). Tick 0 is due when
        the loop starts, if that is after ``t0_s`` (the tasks started beside it ran first: no
        setpoint was due before the loop, so none was missed).
        """
        period = self.params.tick_s
        on_mocap = self.tracker is not None and self.settings.ticks_on_mocap
        t0_s = max(t0_s, self.clock.now_s())
        k = 0
        while True:
            if on_mocap:
                ticked = await self._wait_frame(t0_s, k)
                if ticked is not None:
                    k = ticked
                    continue
            else:
                await self.clock.sleep_until(t0_s + k * period)
            k = self._run_tick(t0_s, k)

    def _run_tick(self, t0_s: float, k: int) -> int:
        """Tick k now (or, started late, the tick of the time it really is); the next k."""
        period = self.params.tick_s
        start = self.clock.now_s()
        behind = int((start - t0_s) / period) - k
        if behind >= 1:        # woke late (a long tick, a stalled process): the missed
            self.stats.overruns += behind        # deadlines are skipped, and this tick
            k += behind                          # runs at the time it really is
        deadline = t0_s + k * period
        mocap_rx = self.tracker.last_rx_s if self.tracker is not None else np.nan
        prepared_s = self._prepare_s if self._prepared_t_s == k * period else np.nan
        try:
            self.tick(k * period)
        except Exception as exc:   # the loop outlives any bug or input it did not foresee
            self.rejected["tick_errors"] += 1
            log.exception("tick at %.2f s failed; every vehicle is sent a hold", k * period)
            self._event_limited(k * period, "tick_failed",
                                error=f"{type(exc).__name__}: {exc}")
            self._hold_everyone()
        self.stats.ticks += 1
        self.stats.timing.append((deadline, start, self.sent_s, mocap_rx, prepared_s))
        elapsed = self.clock.now_s() - start
        self.stats.max_tick_s = max(self.stats.max_tick_s, elapsed)
        return k + 1

    async def _wait_frame(self, t0_s: float, k: int) -> int | None:
        """Open tick k's window, half a period either side of its slot: the first mocap frame
        used in it runs the tick from its callback (the next k is returned); None if none
        came."""
        tracker = self.tracker
        assert tracker is not None
        period = self.params.tick_s
        await self.clock.sleep_until(t0_s + (k - 0.5) * period)
        wait_s = t0_s + (k + 0.5) * period - self.clock.now_s()
        if wait_s <= 0:
            return None
        started = self.clock.now_s()
        try:
            self.prepare(k * period)
        except Exception as exc:    # unprepared: the tick runs it again, in its own handler
            self._prepared_t_s = np.nan
            self._event_limited(k * period, "tick_failed",
                                error=f"before the frame: {type(exc).__name__}: {exc}")
        self._prepare_s = self.clock.now_s() - started
        ticked: asyncio.Future[int] = asyncio.get_running_loop().create_future()

        def on_frame() -> None:
            tracker.on_frame_used = None
            next_k = k + 1
            try:
                next_k = self._run_tick(t0_s, k)
            finally:
                ticked.set_result(next_k)

        tracker.on_frame_used = on_frame
        try:
            with contextlib.suppress(TimeoutError):
                async with asyncio.timeout(wait_s):
                    await asyncio.shield(ticked)   # a timeout must not cancel a result
        finally:
            tracker.on_frame_used = None
        if ticked.done():
            return ticked.result()
        self._prepared_t_s = np.nan     # the clock's tick takes the telemetry as it is then
        return None

    async def run_commands(self) -> None:
        """Hand mission actions to one worker per vehicle (in order per vehicle)."""
        async with asyncio.TaskGroup() as group:
            for i in range(len(self.links)):
                group.create_task(self._vehicle_worker(i))
            while True:
                index, action, alt_m = await self.commands.get()
                self._vehicle_queues[index].put_nowait((action, alt_m))

    async def carry_out(self, index: int, action: str) -> None:
        """Actions beyond the mission's commands (``serve`` adds its own). "arm" (every vehicle
        is armed before the start) and a "land" flown by setpoints need nothing here."""
        if action in ("arm", "land"):
            return
        raise GcsError(f"vehicle {self.ids[index]}: unknown action {action!r}")

    def command_failed(self, index: int, error: str) -> None:
        """A refused action fails the run, unless the vehicle is already given up."""
        if self.ids[index] not in self.state.lost | self.state.alarms:
            self.state.failure = self.state.failure or error
            self.state.done.set()

    async def _vehicle_worker(self, index: int) -> None:
        """Carry out one vehicle's actions through its autopilot adapter; a refusal fails the
        mission (unless the vehicle is already given up)."""
        link, queue = self.links[index], self._vehicle_queues[index]
        while True:
            action, alt_m = await queue.get()
            self._busy[index] = True
            try:
                ap = link.autopilot
                if action == "takeoff":
                    await ap.takeoff(link, alt_m)
                    self._start_flying(index)
                elif action == "land" and ap.land_by_command:
                    await ap.land(link)
                elif action == "disarm":
                    await ap.disarm_landed(link)
                    self._event(self.state.t_s, "disarmed_after_landing", vehicle=link.sys_id)
                elif action == "hold":
                    self.flying.discard(link.sys_id)
                    await link.set_hold()
                else:
                    await self.carry_out(index, action)
            except GcsError as exc:
                self.taking_off.discard(link.sys_id)
                self._event(self.state.t_s, "command_failed", vehicle=link.sys_id,
                            action=action, error=str(exc))
                log.error("vehicle %d: %s failed: %s", link.sys_id, action, exc)
                self.command_failed(index, str(exc))
            finally:
                self._busy[index] = False
