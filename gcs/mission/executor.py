"""Mission executor: a pure state machine fed time and vehicle states, returning guidance.

No clock, no I/O: ``tick(t_s, ...)`` is the only input of time (absolute seconds; the first tick
is mission start). Rows are vehicles, in declaration order (``executor.sys_ids``); positions are
local NED [m] with the ground at down = 0 (docs/conventions.md, docs/missions.md).

Each tick: (1) every vehicle's queue advances (a finished command's successor starts on the same
tick), (2) the script plan issues into queues until a Barrier that does not hold yet or a Sleep
that has not elapsed, (1) and (2) repeat until nothing moves, then (3) the guidance law gives v_d:

* horizontal ``v_d = v_carrot + k_p (carrot - pos)``, saturated to ``s_max_m_s`` in norm;
* vertical: takeoff climbs and land descends at their rate; otherwise
  ``v_carrot_d + clip(k_p (carrot_d - pos_d), ±climb_speed_m_s)``;
* on the ground (not yet taken off, or landed): zero velocity.

On failure (an ``arrive`` timeout) the executor stays failed: the plan stops, queues are dropped,
vehicles that are landing keep landing (and get their "disarm"), every other airborne vehicle
holds the position where it was at the failing tick (phase "hover"). Landing them is the caller's
decision.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from gcs.errors import MissionParseError, MissionRuntimeError
from gcs.mission import model as m

__all__ = ["NUMPY_KERNELS", "TAKEOFF_ALT_TOL_M", "ExecutorKernels", "Guidance", "MissionExecutor",
           "command_done", "guidance_law"]

TAKEOFF_ALT_TOL_M = 0.05
"""A takeoff completes once the vehicle is airborne and within this of its target altitude [m]."""
_TIME_EPS_S = 1e-9  # durations that are sums of tick steps must not miss by one rounding error


@dataclass(frozen=True, eq=False)
class Guidance:
    """What the mission wants this tick. Arrays are read-only; rows are vehicles."""

    vel_des_ned_m_s: np.ndarray
    """Desired velocity v_d (N, 3) [m/s; NED], before collision avoidance."""
    carrot_ned_m: np.ndarray
    """Setpoint being tracked (N, 3) [m; NED]."""
    phase: tuple[str, ...]
    """Per vehicle: "ground", "takeoff", "goto" (and arrive), "hover" (and wait), "land", "idle"."""
    actions: tuple[tuple[int, str], ...]
    """One-shot events this tick, each vehicle's in order: (index, "arm" | "takeoff" | "land" |
    "disarm")."""
    completed: bool
    """The plan is exhausted and every queue is empty."""
    failed: str | None
    """``path:line:col: message`` once the mission has failed, else None."""


@dataclass
class _Track:
    """A vehicle's command queue (internal); its numbers are the executor's array rows."""

    queue: deque[m.Command] = field(default_factory=deque)
    cmd: m.Command | None = None
    abandoned: bool = False


# What a vehicle is executing, one code per row (the guidance law is vectorized over them).
_NONE, _TAKEOFF, _GOTO, _ARRIVE, _HOLD, _LAND = range(6)
_LAW = {m.Takeoff: _TAKEOFF, m.Goto: _GOTO, m.Arrive: _ARRIVE, m.Hover: _HOLD, m.Wait: _HOLD,
        m.Land: _LAND}
# Phases, by code: a law's phase when airborne, then "ground", "idle" and "hover".
_PHASES = ("idle", "takeoff", "goto", "goto", "hover", "land", "ground", "hover")
_P_GROUND, _P_HOVER = 6, 7


class ExecutorKernels(NamedTuple):
    """The per-tick array functions of a :class:`MissionExecutor`: these numpy references
    (:data:`NUMPY_KERNELS`) or their compiled twins (gcs/kernels/guidance_numba.py)."""

    guidance: Callable[..., tuple[np.ndarray, np.ndarray]]
    """(t_s, law, airborne, speed, t_start, start, direction, length, carrot, target_d, pos,
    k_p, s_max, climb) -> (v_d (N, 3), carrot (N, 3)): :func:`guidance_law`."""
    command_done: Callable[..., tuple[np.ndarray, np.ndarray]]
    """(t_s, law, pos, ground, t_start, speed, length, carrot, radius, target_d, duration,
    timeout) -> (done, late) (N,) bool: :func:`command_done`."""


def guidance_law(t_s: float, law: np.ndarray, air: np.ndarray, speed: np.ndarray,
                 t_start_s: np.ndarray, start: np.ndarray, direction: np.ndarray,
                 length_m: np.ndarray, carrot_state: np.ndarray, target_d_m: np.ndarray,
                 pos: np.ndarray, k_p_1_s: float, s_max_m_s: float, climb_speed_m_s: float
                 ) -> tuple[np.ndarray, np.ndarray]:
    """The guidance law over every row (module docstring): v_d and the carrot tracked, from
    each row's law code and the state its command set (MissionExecutor's arrays, unchanged)."""
    elapsed_s = t_s - t_start_s
    goto = air & (law == _GOTO)               # full-row operations: a lab's few vehicles
    travelled_m = np.minimum(speed * elapsed_s, length_m)   # cost no more than one
    carrot = np.where(goto[:, None], start + direction * travelled_m[:, None], carrot_state)
    v_carrot = np.where((goto & (travelled_m < length_m))[:, None], direction * speed[:, None],
                        0.0)
    carrot[:, 2] = np.where(air & (law == _LAND),
                            np.minimum(start[:, 2] + speed * elapsed_s, 0.0), carrot[:, 2])
    rate = (law == _TAKEOFF) | (law == _LAND)
    rate_d = np.where(law == _LAND, speed, np.sign(target_d_m - pos[:, 2]) * speed)
    err = carrot - pos
    vel = v_carrot.copy()
    vel[:, :2] += k_p_1_s * err[:, :2]
    speed_h = np.hypot(vel[:, 0], vel[:, 1])
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):   # taken where > s_max
        scale = np.where(speed_h > s_max_m_s, s_max_m_s / speed_h, 1.0)
    vel[:, :2] *= scale[:, None]
    hold_d = np.clip(k_p_1_s * err[:, 2], -climb_speed_m_s, climb_speed_m_s)
    vel[:, 2] = np.where(rate, rate_d, v_carrot[:, 2] + hold_d)
    vel[~air] = 0.0
    return vel, carrot


def command_done(t_s: float, law: np.ndarray, pos: np.ndarray, ground: np.ndarray,
                 t_start_s: np.ndarray, speed: np.ndarray, length_m: np.ndarray,
                 carrot: np.ndarray, radius_m: np.ndarray, target_d_m: np.ndarray,
                 duration_s: np.ndarray, timeout_s: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray]:
    """(done, late), (N,) bool: each row's command is done at ``t_s``; its arrive timed out
    (the mission fails). From each row's law code and the state its command set."""
    elapsed_s = t_s - t_start_s
    arrived = np.linalg.norm(pos - carrot, axis=1) <= radius_m
    by_law = np.stack([                       # rows in the order of the law codes
        np.zeros(len(ground), bool),                                          # none
        ~ground & (np.abs(pos[:, 2] - target_d_m) <= TAKEOFF_ALT_TOL_M),      # takeoff
        speed * elapsed_s >= length_m - speed * _TIME_EPS_S,                  # goto
        arrived,                                                              # arrive
        elapsed_s >= duration_s - _TIME_EPS_S,                                # hover, wait
        ground])                                                              # land
    late = (law == _ARRIVE) & ~arrived & (elapsed_s > timeout_s + _TIME_EPS_S)
    return by_law[law, np.arange(len(law))], late


NUMPY_KERNELS = ExecutorKernels(guidance_law, command_done)


class _ArriveTimeout(Exception):
    def __init__(self, index: int, message: str) -> None:
        self.index, self.message = index, message


class MissionExecutor:
    """Runs a :class:`~gcs.mission.model.Mission` plan; see the module docstring."""

    def __init__(self, mission: m.Mission, *, s_max_m_s: float, arrive_radius_m: float = 0.3,
                 k_p_1_s: float = 1.0, climb_speed_m_s: float = 0.5,
                 kernels: ExecutorKernels = NUMPY_KERNELS) -> None:
        for name, value in (("s_max_m_s", s_max_m_s), ("arrive_radius_m", arrive_radius_m),
                            ("k_p_1_s", k_p_1_s), ("climb_speed_m_s", climb_speed_m_s)):
            if not (np.isfinite(value) and value > 0.0):
                raise ValueError(f"{name} must be finite and > 0, got {value}")
        for step in mission.plan:
            if isinstance(step, m.Issue) and isinstance(step.command, m.Goto):
                goto = step.command
                if goto.speed_m_s > s_max_m_s:
                    raise MissionParseError(
                        mission.path, goto.line, goto.col,
                        f"goto: speed {goto.speed_m_s:g} m/s exceeds s_max_m_s {s_max_m_s:g} m/s "
                        "(the carrot would outrun the vehicle)")
        self.mission = mission
        self._kernels = kernels
        self.sys_ids = mission.sys_ids
        self.drca_enabled = np.array([v.drca for v in mission.vehicles], dtype=bool)
        self.s_max_m_s, self.arrive_radius_m = float(s_max_m_s), float(arrive_radius_m)
        self.k_p_1_s, self.climb_speed_m_s = float(k_p_1_s), float(climb_speed_m_s)
        self._index = {sys_id: i for i, sys_id in enumerate(self.sys_ids)}
        n = len(mission.vehicles)
        self._tracks = [_Track() for _ in range(n)]
        # per vehicle (rows), set when a command starts: see _start
        self._airborne = np.array([v.start_alt_m > 0.0 for v in mission.vehicles], dtype=bool)
        self._law = np.full(n, _NONE)
        self._t_start_s = np.zeros(n)
        self._carrot_ned_m = np.zeros((n, 3))
        self._start_ned_m = np.zeros((n, 3))
        self._dir_ned = np.zeros((n, 3))
        self._length_m = np.zeros(n)
        self._speed_m_s = np.zeros(n)
        """goto: along its line; takeoff: climb; land: descent [m/s]."""
        self._duration_s = np.full(n, np.inf)
        """hover / wait: how long [s]."""
        self._radius_m = np.zeros(n)
        self._timeout_s = np.full(n, np.inf)
        """arrive: radius [m] and timeout [s]."""
        self._target_d_m = np.zeros(n)
        """takeoff: the altitude climbed to [m; down]."""
        self._queued = np.zeros(n, np.int64)
        """(N,) commands waiting in each vehicle's queue."""
        self._phase_codes = np.full(n, -1)
        self._phases: tuple[str, ...] = ()
        self._pc = 0
        self._wake_s: float | None = None
        self._t0_s: float | None = None
        self._t_last_s = -np.inf
        self.error: MissionRuntimeError | None = None
        """The failure, once failed (``raise executor.error`` to turn it into an exception)."""

    @property
    def t0_s(self) -> float | None:
        """Time of the first tick (mission start) [s], None before it."""
        return self._t0_s

    @property
    def current_commands(self) -> tuple[m.Command | None, ...]:
        """The command each vehicle is executing (None: idle or on the ground)."""
        return tuple(tr.cmd for tr in self._tracks)

    def tick(self, t_s: float, pos_ned_m: np.ndarray, vel_ned_m_s: np.ndarray,
             on_ground: np.ndarray) -> Guidance:
        """Advance to time ``t_s`` [s] given positions (N, 3) [m; NED], velocities (N, 3)
        [m/s; NED; checked, not used yet] and on_ground (N,) bool; return the guidance."""
        pos = self._check_inputs(t_s, pos_ned_m, vel_ned_m_s, on_ground)
        ground = np.asarray(on_ground, dtype=bool)
        if self._t0_s is None:
            self._t0_s = float(t_s)
            self._carrot_ned_m[:] = pos
        self._t_last_s = float(t_s)
        actions: list[tuple[int, str]] = []
        try:
            self._advance(float(t_s), pos, ground, actions)
        except _ArriveTimeout as exc:
            self._fail(exc.index, exc.message, pos)
        return self._guidance(float(t_s), pos, actions)

    def abandon(self, sys_id: int) -> None:
        """Give up on a vehicle (its link is lost): drop its commands, now and later.

        Barriers stop waiting for it and the rest of the mission goes on; the caller keeps it as
        an obstacle and decides what ``completed`` means for the run.
        """
        i = self._index[sys_id]
        track = self._tracks[i]
        track.abandoned = True
        track.queue.clear()
        self._queued[i] = 0
        self._set_cmd(i, None)

    # -- inputs ---------------------------------------------------------------------------------
    def _check_inputs(self, t_s: float, pos: np.ndarray, vel: np.ndarray,
                      on_ground: np.ndarray) -> np.ndarray:
        n = len(self.sys_ids)
        if not np.isfinite(t_s):
            raise ValueError(f"t_s must be finite, got {t_s}")
        if t_s < self._t_last_s:
            raise ValueError(f"time went backwards: t_s {t_s} < previous {self._t_last_s}")
        pos = np.asarray(pos, dtype=np.float64)
        for name, arr, shape in (("pos_ned_m", pos, (n, 3)),
                                 ("vel_ned_m_s", np.asarray(vel), (n, 3)),
                                 ("on_ground", np.asarray(on_ground), (n,))):
            if arr.shape != shape:
                raise ValueError(f"{name} must have shape {shape}, got {arr.shape}")
        if not np.all(np.isfinite(pos)):
            raise ValueError("pos_ned_m must be finite (mark stale vehicles before the executor)")
        return pos

    # -- sequencing -----------------------------------------------------------------------------
    def _advance(self, t_s: float, pos: np.ndarray, ground: np.ndarray,
                 actions: list[tuple[int, str]]) -> None:
        """Finish and start commands, and issue plan steps, until nothing moves. A pass takes
        each vehicle one step (finish its command if done, start its next if idle): a command
        that is done at once finishes in the next pass of the same tick."""
        progressed = True
        while progressed:
            progressed = False
            done, late = self._finishing(t_s, pos, ground)
            idle = self._law == _NONE
            for i in np.flatnonzero(done | late | (idle & (self._queued > 0))).tolist():
                if late[i]:
                    raise self._arrive_timeout(i, pos[i])
                if done[i]:
                    self._finish(i, pos[i], actions)
                tr = self._tracks[i]
                if tr.cmd is None and tr.queue:
                    self._queued[i] -= 1
                    self._start(i, tr.queue.popleft(), t_s, pos[i], actions)
                progressed = True
            follow = ~self._airborne & (self._law == _NONE)   # on the ground the setpoint
            self._carrot_ned_m[follow] = pos[follow]            # follows the vehicle
            if self.error is None:
                progressed |= self._step_plan(t_s)

    def _step_plan(self, t_s: float) -> bool:
        """Issue plan steps until one blocks; True if any step was consumed."""
        start = self._pc
        while self._pc < len(self.mission.plan):
            step = self.mission.plan[self._pc]
            if isinstance(step, m.Issue):
                i = self._index[step.sys_id]
                track = self._tracks[i]
                if not track.abandoned:
                    track.queue.append(step.command)
                    self._queued[i] += 1
            elif isinstance(step, m.Sleep):
                if self._wake_s is None:
                    self._wake_s = t_s + step.duration_s
                if t_s < self._wake_s - _TIME_EPS_S:
                    break
                self._wake_s = None
            else:           # a barrier holds while any of its vehicles has a command
                rows = (slice(None) if step.vehicles is None
                        else [self._index[sys_id] for sys_id in step.vehicles])
                if (self._law[rows] != _NONE).any() or self._queued[rows].any():
                    break
            self._pc += 1
        return self._pc != start

    def _set_cmd(self, i: int, cmd: m.Command | None) -> None:
        self._tracks[i].cmd = cmd
        self._law[i] = _NONE if cmd is None else _LAW[type(cmd)]

    def _start(self, i: int, cmd: m.Command, t_s: float, p: np.ndarray,
               actions: list[tuple[int, str]]) -> None:
        self._set_cmd(i, cmd)
        self._t_start_s[i] = t_s
        carrot = self._carrot_ned_m[i]
        if isinstance(cmd, m.Takeoff):
            if not self._airborne[i]:
                actions += [(i, "arm"), (i, "takeoff")]
                self._airborne[i] = True
            self._target_d_m[i] = -cmd.alt_m
            self._speed_m_s[i] = self.climb_speed_m_s if cmd.speed_m_s is None \
                else cmd.speed_m_s
            carrot[:] = (p[0], p[1], -cmd.alt_m)
        elif isinstance(cmd, m.Goto):
            start = self._start_ned_m[i]
            start[:] = (p[0], p[1], carrot[2])
            down = carrot[2] if cmd.alt_m is None else -cmd.alt_m
            delta = np.array([cmd.north_m, cmd.east_m, down]) - start
            length_m = self._length_m[i] = float(np.linalg.norm(delta))
            self._dir_ned[i] = delta / length_m if length_m > 0.0 else 0.0
            self._speed_m_s[i] = cmd.speed_m_s
            carrot[:] = start
        elif isinstance(cmd, m.Hover | m.Wait):
            self._duration_s[i] = cmd.duration_s
            carrot[:] = (p[0], p[1], carrot[2] if self._airborne[i] else p[2])
        elif isinstance(cmd, m.Land):
            actions.append((i, "land"))
            self._speed_m_s[i] = self._land_speed(cmd)
            self._start_ned_m[i] = carrot
        else:                        # Arrive keeps the carrot where the previous command left it
            assert isinstance(cmd, m.Arrive)
            self._radius_m[i] = self.arrive_radius_m if cmd.radius_m is None else cmd.radius_m
            self._timeout_s[i] = cmd.timeout_s

    def _finishing(self, t_s: float, pos: np.ndarray, ground: np.ndarray
                   ) -> tuple[np.ndarray, np.ndarray]:
        """(done, late), (N,) bool: each vehicle's command is done at ``t_s``; its arrive timed
        out (the mission fails)."""
        return self._kernels.command_done(
            t_s, self._law, pos, ground, self._t_start_s, self._speed_m_s, self._length_m,
            self._carrot_ned_m, self._radius_m, self._target_d_m, self._duration_s,
            self._timeout_s)

    def _arrive_timeout(self, i: int, p: np.ndarray) -> _ArriveTimeout:
        cmd = self._tracks[i].cmd
        assert isinstance(cmd, m.Arrive)
        n, e, d = self._carrot_ned_m[i]
        dist_m = float(np.linalg.norm(p - self._carrot_ned_m[i]))
        return _ArriveTimeout(i, f"arrive timeout: vehicle {self.sys_ids[i]} not within "
                                 f"{self._radius_m[i]:g} m of (north {n:.2f}, east {e:.2f}, "
                                 f"alt {-d:.2f}) after {cmd.timeout_s:g} s "
                                 f"(distance {dist_m:.2f} m)")

    def _finish(self, i: int, p: np.ndarray, actions: list[tuple[int, str]]) -> None:
        law = self._law[i]
        if law == _GOTO:
            self._carrot_ned_m[i] = self._start_ned_m[i] + self._dir_ned[i] * self._length_m[i]
        elif law == _LAND:
            actions.append((i, "disarm"))
            self._airborne[i] = False
            self._carrot_ned_m[i] = p
        self._set_cmd(i, None)

    def _fail(self, index: int, message: str, pos: np.ndarray) -> None:
        cmd = self._tracks[index].cmd
        assert cmd is not None
        self.error = MissionRuntimeError(self.mission.path, cmd.line, cmd.col, message)
        self._queued[:] = 0
        for i, tr in enumerate(self._tracks):
            tr.queue.clear()
            if self._law[i] == _LAND:
                continue
            if self._airborne[i]:
                p, carrot = pos[i], self._carrot_ned_m[i]
                carrot[:] = (p[0], p[1], p[2] if self._law[i] == _TAKEOFF else carrot[2])
            self._set_cmd(i, None)

    # -- guidance law ---------------------------------------------------------------------------
    def _guidance(self, t_s: float, pos: np.ndarray, actions: list[tuple[int, str]]) -> Guidance:
        law, air = self._law, self._airborne
        vel, carrot = self._kernels.guidance(t_s, law, air, self._speed_m_s, self._t_start_s,
                                   self._start_ned_m, self._dir_ned, self._length_m,
                                   self._carrot_ned_m, self._target_d_m, pos, self.k_p_1_s,
                                   self.s_max_m_s, self.climb_speed_m_s)
        codes = np.where(air, law, _P_GROUND)
        if self.error is not None:
            codes[air & (law == _NONE)] = _P_HOVER
        if not np.array_equal(codes, self._phase_codes):
            self._phase_codes = codes
            self._phases = tuple(_PHASES[k] for k in codes)
        vel.setflags(write=False)
        carrot.setflags(write=False)
        done = (self.error is None and self._pc == len(self.mission.plan)
                and not (self._law != _NONE).any() and not self._queued.any())
        return Guidance(vel, carrot, self._phases, tuple(actions), done,
                        None if self.error is None else str(self.error))

    def _land_speed(self, cmd: m.Land) -> float:
        return self.climb_speed_m_s if cmd.speed_m_s is None else cmd.speed_m_s
