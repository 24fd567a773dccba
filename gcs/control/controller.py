"""The one controller step, shared by the daemon and the lockstep simulation.

``Controller.step(snapshot)`` is pure (no clock, no I/O): from one frozen snapshot of the fleet it
runs the mission executor (v_d), the avoidance method (by default the command path: u_d -> DRCA ->
setpoint), the separation metrics and the event rules, and returns a :class:`TickOutput`. The
daemon builds the snapshot from mocap and MAVLink and carries the output out over the radio; the
simulation builds it from the vehicle model and integrates the output. Whatever differs between
the two lives in their adapters, not here: one on-ground rule (the snapshot's ``on_ground``:
the autopilot's landed state where it reports one, the model's ground contact in simulation),
one event set, one set of metrics (docs/daemon.md, "One controller").
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass, field

import numpy as np

from gcs.core import drca
from gcs.core.command import CommandOutput, DrcaStep, run_path, setpoints_sane
from gcs.core.fleet_state import airborne
from gcs.core.params import DrcaParams
from gcs.core.separation import SeparationTracker
from gcs.mission.executor import MissionExecutor
from gcs.mission.model import Mission

#: (pos_ned_m, vel_ned_m_s, vel_des_ned_m_s, present, d_sep_m) -> CommandOutput
Avoider = Callable[[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray | None],
                   CommandOutput]

Event = tuple[str, dict[str, object]]
"""(kind, fields): what the flight log, Zenoh and the console get."""


@dataclass(frozen=True, slots=True)
class Snapshot:
    """What one tick runs on, for N vehicles in the mission's order (rows)."""

    t_s: float
    """Mission clock [s]: 0 at the first tick."""
    pos_ned_m: np.ndarray
    """(N, 3) position [m; NED]; NaN where never seen."""
    vel_ned_m_s: np.ndarray
    """(N, 3) velocity [m/s; NED]; NaN where never seen."""
    on_ground: np.ndarray
    """(N,) bool: on the ground (the autopilot's landed state, or the model's contact)."""
    fresh: np.ndarray
    """(N,) bool: the state is current; only these vehicles may be sent setpoints."""
    d_sep_m: np.ndarray | None = None
    """(N,) per-vehicle separation (grown for stale vehicles) [m]; None: params.d_sep_m."""
    excluded: np.ndarray | None = None
    """(N,) bool: vehicles that must get no setpoints (lost, alarmed, landing on their own)."""


@dataclass(frozen=True, slots=True)
class TickOutput:
    """Everything one tick decided. Arrays are rows of vehicles."""

    t_s: float
    command: CommandOutput
    """What the avoidance method commanded (every intermediate, for the log)."""
    pos_ned_m: np.ndarray
    """(N, 3) the positions the tick ran on (a never-seen vehicle: its start pad) [m; NED]."""
    vel_ned_m_s: np.ndarray
    """(N, 3) the velocities the tick ran on (never seen: zero) [m/s; NED]."""
    present: np.ndarray
    """(N,) bool: airborne, avoided and avoiding, counted in the metrics."""
    phase: tuple[str, ...]
    """Per vehicle mission phase ("ground", "takeoff", "goto", "hover", "land", "idle")."""
    actions: tuple[tuple[int, str], ...]
    """Mission actions to carry out now, (row, "arm" | "takeoff" | "land" | "disarm")."""
    send: np.ndarray
    """(N,) bool: vehicles to send a setpoint to this tick."""
    sane: np.ndarray
    """(N,) bool: the setpoint passed the last gate; where False a zero-velocity hold goes out."""
    events: tuple[Event, ...]
    done: bool
    """The mission ended this tick or before (completed or failed)."""


@dataclass
class RunOutcome:
    """How the run is going; read by the summary."""

    started: bool = False
    done: bool = False
    completed: bool = False
    failure: str | None = None
    abandoned: dict[int, str] = field(default_factory=dict)
    """sys_id -> why the mission gave up on it (link lost, velocity alarm, autopilot)."""


def separation_events(ids: list[int], pairs: Iterable[tuple[int, int]], conflict: np.ndarray,
                      previous: np.ndarray) -> list[Event]:
    """The events of one tick's separation check: each pair newly below d_sep, and each vehicle
    entering or leaving conflict since ``previous`` (rows -> system ids by ``ids``)."""
    events: list[Event] = [("separation_below_d_sep", {"vehicles": [ids[i], ids[j]]})
                           for i, j in pairs]
    conflict = np.asarray(conflict, bool)
    for row in np.flatnonzero(conflict != previous):
        events.append(("conflict_entered" if conflict[row] else "conflict_left",
                       {"vehicle": ids[row]}))
    return events


class Controller:
    """The per-tick logic of one mission on N vehicles."""

    def __init__(self, mission: Mission, params: DrcaParams, *, command_path: str = "velocity",
                 avoid: Avoider | None = None, drca_step: DrcaStep = drca.step) -> None:
        self.mission, self.params, self.command_path = mission, params, command_path
        n = len(mission.vehicles)
        self.ids = [v.sys_id for v in mission.vehicles]
        self.executor = MissionExecutor(mission, s_max_m_s=params.s_max_m_s)
        self.active = np.array([v.drca for v in mission.vehicles], bool)
        self.metrics = SeparationTracker(n, params.d_sep_m, radius_m=params.gamma_m)
        self.outcome = RunOutcome()
        self.max_speed_m_s = 0.0
        self.hold_all = False
        """Shutdown: the mission stops and every vehicle is commanded to hold still."""
        self._avoid = avoid or self._command_path
        self._drca_step = drca_step
        self._start_ned_m = np.array([[*v.start_ne_m, -v.start_alt_m] for v in mission.vehicles],
                                     dtype=float).reshape(n, 3)
        self._conflict = np.zeros(n, bool)
        self.last: TickOutput | None = None

    def _command_path(self, pos: np.ndarray, vel: np.ndarray, v_d: np.ndarray,
                      present: np.ndarray, d_sep_m: np.ndarray | None) -> CommandOutput:
        return run_path(self.command_path, pos, vel, v_d, self.params, active=self.active,
                        present=present, d_sep_m=d_sep_m, drca_step=self._drca_step)

    def start(self) -> None:
        """The mission starts at the next tick (the vehicles are armed and ready)."""
        self.outcome.started = True

    def abandon(self, sys_id: int, reason: str) -> None:
        """Give up on one vehicle: its commands are dropped, the run will not be completed."""
        if sys_id in self.outcome.abandoned:
            return
        self.outcome.abandoned[sys_id] = reason
        self.executor.abandon(sys_id)

    def sanitize(self, pos_ned_m: np.ndarray, vel_ned_m_s: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(pos, vel, known): a row not finite (a vehicle never seen) is put on its start pad
        at rest, so nothing downstream ever sees a NaN; ``known`` marks the finite rows."""
        known = np.isfinite(pos_ned_m).all(axis=1) & np.isfinite(vel_ned_m_s).all(axis=1)
        pos = np.where(known[:, None], pos_ned_m, self._start_ned_m)
        vel = np.where(known[:, None], vel_ned_m_s, 0.0)
        return pos, vel, known

    def step(self, snap: Snapshot) -> TickOutput:
        n = len(self.ids)
        pos, vel, known = self.sanitize(snap.pos_ned_m, snap.vel_ned_m_s)
        events: list[Event] = []
        actions: tuple[tuple[int, str], ...] = ()
        if self.outcome.started and not self.hold_all:
            # after a failure the executor still guides: landing vehicles land, the rest hold
            guidance = self.executor.tick(snap.t_s, pos, vel, np.asarray(snap.on_ground, bool))
            v_d, phase, actions = guidance.vel_des_ned_m_s, guidance.phase, guidance.actions
            if (guidance.completed or guidance.failed) and not self.outcome.done:
                self._finish(guidance.completed, guidance.failed)
        else:
            v_d, phase = np.zeros_like(pos), ("ground",) * n
        present = airborne(pos) & known
        out = self._avoid(pos, vel, v_d, present, snap.d_sep_m)
        res = out.drca
        pairs = self.metrics.update(pos[:, :2], present, res.in_bound, res.conflict)
        events += separation_events(self.ids, pairs, res.conflict, self._conflict)
        self._conflict = np.asarray(res.conflict, bool).copy()
        for i, action in actions:
            events.append((action, {"vehicle": self.ids[i]}))
        self.max_speed_m_s = max(self.max_speed_m_s,
                                 float(np.linalg.norm(vel[:, :2], axis=1).max(initial=0.0)))
        excluded = np.zeros(n, bool) if snap.excluded is None else np.asarray(snap.excluded)
        abandoned = np.isin(self.ids, list(self.outcome.abandoned))
        send = np.asarray(snap.fresh, bool) & ~excluded & ~abandoned
        self.last = TickOutput(snap.t_s, out, pos, vel, present, tuple(phase), tuple(actions),
                               send, setpoints_sane(out, self.params), tuple(events),
                               self.outcome.done)
        return self.last

    def _finish(self, completed: bool, failed: str | None) -> None:
        outcome = self.outcome
        outcome.done = True
        outcome.failure = failed
        outcome.completed = completed and failed is None and not outcome.abandoned

    def fail(self, reason: str) -> None:
        """End the run as failed from outside (a refused command, a signal)."""
        if not self.outcome.done:
            self.outcome.done = True
            self.outcome.failure = reason
            self.outcome.completed = False
