"""The one controller: every vehicle it is given, any number of runs (docs/daemon.md).

Pure (no clock, no I/O): ``step(snapshot) -> TickOutput`` is the tick's whole logic for
``drca-gcs serve`` (the configured vehicles, runs coming and going), and, through
:class:`gcs.control.controller.Controller` (one run on its own vehicles), for ``drca-gcs run``
and the lockstep simulation. Rows are the vehicles in the order given. Each tick, from one
frozen snapshot:

* a vehicle in a started run gets v_d from that run's executor (one executor per run, on its
  rows);
* any other airborne vehicle holds the position it had when it became idle (before its run
  started, after it ended, rejoined after a lost link, an operator's ``hold``, ``hold_all``), or
  descends on an operator's ``land``; one on the ground gets zero;
* the avoidance method (by default the command path: v_d -> DRCA -> setpoint) runs over all rows,
  so vehicles of different runs and idle hoverers avoid each other; each run's metrics are
  taken over all rows while it runs.

Carrying out the actions (arm, takeoff, land, disarm) is the caller's (gcs/daemon, gcs/service,
gcs/sim/lockstep).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from gcs.control.tick import (
    Avoider,
    ConflictEvents,
    Event,
    RunOutcome,
    Snapshot,
    TickOutput,
    separation_events,
)
from gcs.core import command, drca
from gcs.core.command import CommandOutput, DrcaStep, RunPath, head_rows, setpoints_sane
from gcs.core.fleet_state import airborne
from gcs.core.params import DrcaParams
from gcs.core.remote_fleet import Obstacles
from gcs.core.separation import SeparationTracker
from gcs.mission.executor import NUMPY_KERNELS, ExecutorKernels, MissionExecutor
from gcs.mission.model import Command, Mission

#: Gain of the idle hold on its position error [1/s], and its climb/descent limit [m/s] (the
#: mission executor's defaults: an idle vehicle is guided like a hovering one).
HOLD_K_P_1_S, HOLD_CLIMB_M_S = 1.0, 0.5
#: Descent speed of an operator's ``land`` [m/s] (the mission language's default land speed).
LAND_SPEED_M_S = 0.5

IDLE, HOLD, LAND = "idle", "hold", "land"
_IDLE_GROUND = np.array(["idle", "ground"], dtype=object)


@dataclass
class FleetRun:
    """One mission running on some of the fleet's rows."""

    run_id: str
    mission: Mission
    rows: np.ndarray
    """(M,) fleet rows of the mission's vehicles, in the mission's order."""
    executor: MissionExecutor
    metrics: SeparationTracker
    outcome: RunOutcome = field(default_factory=RunOutcome)
    t0_s: float = 0.0
    t_s: float = 0.0
    max_speed_m_s: float = 0.0
    phase: tuple[str, ...] = ()
    go: bool = True
    """The executor runs; until then the run's vehicles are guided as idle ones."""
    flies: np.ndarray = field(init=False)
    """(M,) still in the run (not abandoned), in the mission's order."""
    every_row: bool = False
    """The run is on every row of its controller, in their order (``drca-gcs run``, the
    lockstep simulation): while none is abandoned, its executor reads the tick's arrays
    themselves rather than gathered copies."""

    def __post_init__(self) -> None:
        self.flies = np.ones(len(self.rows), bool)

    @property
    def sys_ids(self) -> list[int]:
        return list(self.executor.sys_ids)


class FleetController:
    """The per-tick logic of the whole fleet; see the module docstring."""

    def __init__(self, ids: list[int], params: DrcaParams, *, command_path: str = "velocity",
                 avoid: Avoider | None = None, drca_step: DrcaStep = drca.step,
                 executor_kernels: ExecutorKernels = NUMPY_KERNELS,
                 run_path: RunPath = command.run_path) -> None:
        n = len(ids)
        self.ids, self.params, self.command_path = list(ids), params, command_path
        self._avoid = avoid or self._command_path
        """The avoidance method: the command path by default (lockstep may fly ORCA)."""
        self._drca_step = drca_step
        self._run_path = run_path
        """The command path's implementation (the reference or its compiled twin)."""
        self._executor_kernels = executor_kernels
        """Every run's executor's guidance law and command-completion test (the numpy
        references or their compiled twins)."""
        self._border: Obstacles | None = None
        """While a tick runs with obstacles (other shards' vehicles): them."""
        self.runs: dict[str, FleetRun] = {}
        """Runs not yet finished, by id."""
        self.run_of: dict[int, str] = {}
        """sys_id -> the id of the run it belongs to."""
        self.mode = [IDLE] * n
        """Per row, when in no run: "idle" (no target), "hold" (its target) or "land"."""
        self.active = np.ones(n, bool)
        """(N,) runs DRCA: a run's ``drca => 0`` vehicles do not (they are still obstacles)."""
        self.target_ned_m = np.full((n, 3), np.nan)
        """(N, 3) idle rows' hold target [m; NED]; NaN: take the position at the next tick."""
        self.pad_ned_m = np.zeros((n, 3))
        """(N, 3) where a never-seen row is put: its last run's start pad, else the origin."""
        self.metrics = SeparationTracker(n, params.d_sep_m, radius_m=params.gamma_m)
        """Fleet-wide metrics since the service started."""
        self.outcome = RunOutcome(started=True)
        """For the daemon's loop; the fleet itself never finishes."""
        self.hold_all = False
        """Shutdown: no run is guided, every airborne vehicle holds its position."""
        self.max_speed_m_s = 0.0
        self._conflicts = ConflictEvents(n)
        self._stepped: list[FleetRun] = []
        """The runs the last step guided (their speeds go into their metrics)."""
        self.last: TickOutput | None = None

    # ---- runs ----------------------------------------------------------------------------
    def start_run(self, run_id: str, mission: Mission, *, go: bool = True,
                  metrics: SeparationTracker | None = None) -> FleetRun:
        """Add a run on the mission's vehicles (every one given and in no run: the caller
        checked; a ValueError otherwise). It is guided from the next tick (``go``), or once
        ``go`` is set. ``metrics``: the tracker to count it in (the controller's own for a run
        over all its rows from its first tick), else a new one."""
        rows = np.array([self.ids.index(v.sys_id) for v in mission.vehicles], dtype=int)
        busy = [s for s in mission.sys_ids if s in self.run_of]
        if busy or run_id in self.runs:
            raise ValueError(f"run {run_id}: vehicle(s) {busy} are in another run")
        run = FleetRun(run_id, mission, rows,
                       MissionExecutor(mission, s_max_m_s=self.params.s_max_m_s,
                                       kernels=self._executor_kernels),
                       metrics or SeparationTracker(len(self.ids), self.params.d_sep_m,
                                                    radius_m=self.params.gamma_m), go=go,
                       every_row=bool(np.array_equal(rows, np.arange(len(self.ids)))))
        self.runs[run_id] = run
        for r, v in zip(rows, mission.vehicles, strict=True):
            self.run_of[self.ids[r]] = run_id
            self.mode[r], self.active[r] = IDLE, bool(v.drca)
            self.pad_ned_m[r] = (*v.start_ne_m, -v.start_alt_m)
        return run

    def finish_run(self, run_id: str, failure: str | None) -> FleetRun:
        """End a run (``failure`` None: as the executor says); its airborne vehicles hold."""
        run = self.runs.pop(run_id)
        if not run.outcome.done:
            run.outcome.done, run.outcome.failure = True, failure
            run.outcome.completed = False
        for r in run.rows:
            if self.run_of.get(self.ids[r]) == run_id:
                del self.run_of[self.ids[r]]
            if self.ids[r] not in self.run_of:       # (an abandoned one may be in a new run)
                self.mode[r], self.target_ned_m[r], self.active[r] = HOLD, np.nan, True
        return run

    def abandon(self, sys_id: int, reason: str) -> None:
        """Give up on one vehicle in its run (link lost, alarm, autopilot): the run goes on
        without it and will not be completed; the vehicle holds when it can."""
        run_id = self.run_of.get(sys_id)
        if run_id is not None:
            run = self.runs[run_id]
            if sys_id not in run.outcome.abandoned:
                run.outcome.abandoned[sys_id] = reason
                run.executor.abandon(sys_id)
            del self.run_of[sys_id]
        row = self.ids.index(sys_id)
        if run_id is not None:
            run.flies[run.rows == row] = False
        self.mode[row], self.target_ned_m[row], self.active[row] = HOLD, np.nan, True

    def hold(self, row: int) -> None:
        """The row holds where it is at the next tick (it must be in no run)."""
        self.mode[row], self.target_ned_m[row] = HOLD, np.nan

    def land(self, row: int) -> None:
        """The row descends where it is at the next tick (it must be in no run)."""
        self.mode[row], self.target_ned_m[row] = LAND, np.nan

    @property
    def current_commands(self) -> tuple[Command | None, ...]:
        """Per fleet row, the mission command it executes (None: in no run, or idle)."""
        cmds: list[Command | None] = [None] * len(self.ids)
        for run in self.runs.values():
            for r, cmd in zip(run.rows, run.executor.current_commands, strict=True):
                cmds[r] = cmd
        return tuple(cmds)

    # ---- one tick ------------------------------------------------------------------------
    def _command_path(self, pos: np.ndarray, vel: np.ndarray, v_d: np.ndarray,
                      present: np.ndarray, d_sep_m: np.ndarray | None) -> CommandOutput:
        active, priority = self.active, None
        if self._border is not None:                # rows beyond the controller's: obstacles
            active = np.concatenate((active, self._border.cooperating))
            priority = self._border.priority(np.asarray(self.ids))
        return self._run_path(self.command_path, pos, vel, v_d, self.params, active=active,
                              present=present, d_sep_m=d_sep_m, priority=priority,
                              drca_step=self._drca_step)

    def _avoid_with(self, obstacles: Obstacles | None, pos: np.ndarray, vel: np.ndarray,
                    v_d: np.ndarray, present: np.ndarray,
                    d_sep_m: np.ndarray | None) -> CommandOutput:
        """The avoidance method over the controller's rows and, after them, the obstacles
        (airborne ones present; their v_d is the one their shard sent). A cooperating obstacle
        is an active row (its own shard flies it on the same DRCA: the barrier gives each side
        half of the pair), the others are not; deadlock breaking orders the rows as every shard
        does (Obstacles.priority); the output's rows are the controller's."""
        if obstacles is None or not len(obstacles):
            return self._avoid(pos, vel, v_d, present, d_sep_m)
        n = len(pos)
        own_d_sep = np.full(n, self.params.d_sep_m) if d_sep_m is None else d_sep_m
        self._border = obstacles
        try:
            out = self._avoid(np.concatenate((pos, obstacles.pos_ned_m)),
                              np.concatenate((vel, obstacles.vel_ned_m_s)),
                              np.concatenate((v_d, obstacles.vel_des_ned_m_s)),
                              np.concatenate((present, airborne(obstacles.pos_ned_m))),
                              np.concatenate((own_d_sep, obstacles.d_sep_m)))
        finally:
            self._border = None
        return head_rows(out, n)

    def sanitize(self, pos_ned_m: np.ndarray, vel_ned_m_s: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(pos, vel, known): a row never seen is put on its pad (``pad_ned_m``) at rest, so
        nothing downstream sees a NaN (it is not present: nobody avoids it); ``known`` marks
        the finite rows."""
        known = np.isfinite(pos_ned_m).all(axis=1) & np.isfinite(vel_ned_m_s).all(axis=1)
        pos = np.where(known[:, None], pos_ned_m, self.pad_ned_m)
        vel = np.where(known[:, None], vel_ned_m_s, 0.0)
        return pos, vel, known

    def step(self, snap: Snapshot) -> TickOutput:
        n = len(self.ids)
        if snap.known is None:
            pos, vel, known = self.sanitize(snap.pos_ned_m, snap.vel_ned_m_s)
        else:
            pos, vel, known = snap.pos_ned_m, snap.vel_ned_m_s, snap.known
        ground = np.asarray(snap.on_ground, bool)
        v_d = np.zeros_like(pos)
        phase = _IDLE_GROUND[ground.astype(np.intp)]       # (N,) names, set row-wise below
        actions: list[tuple[int, str]] = []
        events: list[Event] = []
        guided = np.zeros(n, bool)
        self._stepped = [r for r in self.runs.values() if r.go and not self.hold_all]
        for run in self._stepped:
            guided |= self._step_run(run, snap.t_s, pos, vel, ground, v_d, phase, actions,
                                     events)
        actions += self._step_idle(~guided & known, pos, ground, v_d, phase)
        present = airborne(pos) & known
        out = self._avoid_with(snap.obstacles, pos, vel, v_d, present, snap.d_sep_m)
        excluded = np.zeros(n, bool) if snap.excluded is None else np.asarray(snap.excluded)
        send = np.asarray(snap.fresh, bool) & ~excluded
        self.last = TickOutput(snap.t_s, out, pos, vel, present, tuple(phase), tuple(actions),
                               send, setpoints_sane(out, self.params), tuple(events),
                               self.outcome.done)
        return self.last

    def account(self, tick: TickOutput) -> tuple[Event, ...]:
        """The metrics of the tick just stepped (separation, conflict re-entries, speed) and its
        separation events. Once after every :meth:`step`; the daemon calls it after the
        setpoints are out, since nothing here changes them."""
        res, pos_ne_m, present = tick.command.drca, tick.pos_ned_m[:, :2], tick.present
        for run in self.runs.values():
            if run.metrics is not self.metrics:
                run.metrics.update(pos_ne_m, present, res.in_bound, res.conflict)
        pairs = self.metrics.update(pos_ne_m, present, res.in_bound, res.conflict)
        events = separation_events(self.ids, pairs,
                                   *self._conflicts.update(tick.t_s, res.conflict))
        speed_m_s = np.linalg.norm(tick.vel_ned_m_s[:, :2], axis=1)
        for run in self._stepped:
            run.max_speed_m_s = max(run.max_speed_m_s,
                                    float(speed_m_s[run.rows].max(initial=0.0)))
        self.max_speed_m_s = max(self.max_speed_m_s, float(speed_m_s.max(initial=0.0)))
        return tuple(events)

    def _step_run(self, run: FleetRun, t_s: float, pos: np.ndarray, vel: np.ndarray,
                  ground: np.ndarray, v_d: np.ndarray, phase: np.ndarray,
                  actions: list[tuple[int, str]], events: list[Event]) -> np.ndarray:
        """One tick of one run's executor; returns (N,) the rows it guided (not abandoned).
        After a failure it still guides (landing vehicles land, the rest hover) until the
        caller ends the run."""
        rows = run.rows
        if not run.outcome.started:
            run.outcome.started, run.t0_s = True, t_s
        flies = run.flies
        if run.every_row and flies.all():       # the same rows, without six gathers
            g = run.executor.tick(t_s, pos, vel, ground)
            v_d[:] = g.vel_des_ned_m_s
            phase[:] = g.phase
            guided = np.ones(len(self.ids), bool)
        else:
            g = run.executor.tick(t_s, pos[rows], vel[rows], ground[rows])
            mine = rows[flies]
            v_d[mine] = g.vel_des_ned_m_s[flies]
            phase[mine] = np.asarray(g.phase, dtype=object)[flies]
            guided = np.zeros(len(self.ids), bool)
            guided[mine] = True
        run.t_s = t_s
        run.phase = g.phase
        for k, action in g.actions:
            actions.append((int(rows[k]), action))
            events.append((action, {"vehicle": self.ids[rows[k]], "run": run.run_id}))
        if (g.completed or g.failed) and not run.outcome.done:
            run.outcome.done = True
            run.outcome.failure = g.failed
            run.outcome.completed = g.completed and g.failed is None \
                and not run.outcome.abandoned
        return guided

    def _step_idle(self, idle: np.ndarray, pos: np.ndarray, ground: np.ndarray,
                   v_d: np.ndarray, phase: np.ndarray) -> list[tuple[int, str]]:
        """Guidance of the rows no run guides (and known): hold, land, or nothing on the
        ground."""
        actions: list[tuple[int, str]] = []
        if self.hold_all:
            for r in np.flatnonzero(idle & ~ground):
                if self.mode[r] != LAND:
                    self.mode[r] = HOLD
        for r in np.flatnonzero(idle):
            mode = self.mode[r]
            if mode == LAND and ground[r]:
                actions.append((int(r), "disarm"))
                self.mode[r], self.target_ned_m[r] = IDLE, np.nan
                continue
            if ground[r] and mode == HOLD:
                self.mode[r], self.target_ned_m[r] = IDLE, np.nan
            if self.mode[r] == IDLE:
                if not ground[r]:         # airborne with no orders (e.g. rejoined): hold
                    self.mode[r] = HOLD
                else:
                    continue
            if not np.isfinite(self.target_ned_m[r]).all():
                self.target_ned_m[r] = pos[r]
            err = self.target_ned_m[r] - pos[r]
            h = HOLD_K_P_1_S * err[:2]
            norm = float(np.linalg.norm(h))
            if norm > self.params.s_max_m_s:
                h *= self.params.s_max_m_s / norm
            v_d[r, :2] = h
            if self.mode[r] == LAND:
                v_d[r, 2], phase[r] = LAND_SPEED_M_S, "land"
            else:
                v_d[r, 2] = np.clip(HOLD_K_P_1_S * err[2], -HOLD_CLIMB_M_S, HOLD_CLIMB_M_S)
                phase[r] = "hover"
        return actions
