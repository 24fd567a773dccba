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
from dataclasses import dataclass, field

import numpy as np

from gcs.errors import MissionParseError, MissionRuntimeError
from gcs.mission import model as m

__all__ = ["TAKEOFF_ALT_TOL_M", "Guidance", "MissionExecutor"]

TAKEOFF_ALT_TOL_M = 0.05
"""A takeoff completes once the vehicle is airborne and within this of its target altitude [m]."""
_TIME_EPS_S = 1e-9  # durations that are sums of tick steps must not miss by one rounding error
_GROUND, _TRACK, _RATE = 0, 1, 2  # vertical modes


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
    """One-shot events this tick, in order: (index, "arm" | "takeoff" | "land" | "disarm")."""
    completed: bool
    """The plan is exhausted and every queue is empty."""
    failed: str | None
    """``path:line:col: message`` once the mission has failed, else None."""


@dataclass
class _Track:
    """Mutable per-vehicle state (internal)."""

    airborne: bool
    queue: deque[m.Command] = field(default_factory=deque)
    cmd: m.Command | None = None
    t_start_s: float = 0.0
    carrot_ned_m: np.ndarray = field(default_factory=lambda: np.zeros(3))
    start_ned_m: np.ndarray = field(default_factory=lambda: np.zeros(3))
    dir_ned: np.ndarray = field(default_factory=lambda: np.zeros(3))
    length_m: float = 0.0
    abandoned: bool = False


class _ArriveTimeout(Exception):
    def __init__(self, index: int, message: str) -> None:
        self.index, self.message = index, message


class MissionExecutor:
    """Runs a :class:`~gcs.mission.model.Mission` plan; see the module docstring."""

    def __init__(self, mission: m.Mission, *, s_max_m_s: float, arrive_radius_m: float = 0.3,
                 k_p_1_s: float = 1.0, climb_speed_m_s: float = 0.5) -> None:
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
        self.sys_ids = mission.sys_ids
        self.drca_enabled = np.array([v.drca for v in mission.vehicles], dtype=bool)
        self.s_max_m_s, self.arrive_radius_m = float(s_max_m_s), float(arrive_radius_m)
        self.k_p_1_s, self.climb_speed_m_s = float(k_p_1_s), float(climb_speed_m_s)
        self._index = {sys_id: i for i, sys_id in enumerate(self.sys_ids)}
        self._tracks = [_Track(airborne=v.start_alt_m > 0.0) for v in mission.vehicles]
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
            for tr, p in zip(self._tracks, pos, strict=True):
                tr.carrot_ned_m = p.copy()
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
        track = self._tracks[self._index[sys_id]]
        track.abandoned = True
        track.queue.clear()
        track.cmd = None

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
        progressed = True
        while progressed:
            progressed = False
            for i in range(len(self._tracks)):
                progressed |= self._step_vehicle(i, t_s, pos, ground, actions)
            if self.error is None:
                progressed |= self._step_plan(t_s)

    def _step_plan(self, t_s: float) -> bool:
        """Issue plan steps until one blocks; True if any step was consumed."""
        start = self._pc
        while self._pc < len(self.mission.plan):
            step = self.mission.plan[self._pc]
            if isinstance(step, m.Issue):
                track = self._tracks[self._index[step.sys_id]]
                if not track.abandoned:
                    track.queue.append(step.command)
            elif isinstance(step, m.Sleep):
                if self._wake_s is None:
                    self._wake_s = t_s + step.duration_s
                if t_s < self._wake_s - _TIME_EPS_S:
                    break
                self._wake_s = None
            else:
                ids = self.sys_ids if step.vehicles is None else step.vehicles
                tracks = [self._tracks[self._index[sys_id]] for sys_id in ids]
                if any(tr.cmd is not None or tr.queue for tr in tracks):
                    break
            self._pc += 1
        return self._pc != start

    def _step_vehicle(self, i: int, t_s: float, pos: np.ndarray, ground: np.ndarray,
                      actions: list[tuple[int, str]]) -> bool:
        """Start/finish commands of vehicle i until one is running; True if any finished."""
        tr = self._tracks[i]
        finished = False
        while True:
            if tr.cmd is None:
                if not tr.queue:
                    break
                self._start(i, tr.queue.popleft(), t_s, pos[i], actions)
            if not self._done(i, t_s, pos[i], bool(ground[i])):
                break
            self._finish(i, pos[i], actions)
            finished = True
        if not tr.airborne and tr.cmd is None:
            tr.carrot_ned_m = pos[i].copy()  # on the ground the setpoint follows the vehicle
        return finished

    def _start(self, i: int, cmd: m.Command, t_s: float, p: np.ndarray,
               actions: list[tuple[int, str]]) -> None:
        tr = self._tracks[i]
        tr.cmd, tr.t_start_s = cmd, t_s
        if isinstance(cmd, m.Takeoff):
            if not tr.airborne:
                actions += [(i, "arm"), (i, "takeoff")]
                tr.airborne = True
            tr.carrot_ned_m = np.array([p[0], p[1], -cmd.alt_m])
        elif isinstance(cmd, m.Goto):
            tr.start_ned_m = np.array([p[0], p[1], tr.carrot_ned_m[2]])
            down = tr.carrot_ned_m[2] if cmd.alt_m is None else -cmd.alt_m
            delta = np.array([cmd.north_m, cmd.east_m, down]) - tr.start_ned_m
            tr.length_m = float(np.linalg.norm(delta))
            tr.dir_ned = delta / tr.length_m if tr.length_m > 0.0 else np.zeros(3)
            tr.carrot_ned_m = tr.start_ned_m.copy()
        elif isinstance(cmd, m.Hover | m.Wait):
            down = tr.carrot_ned_m[2] if tr.airborne else p[2]
            tr.carrot_ned_m = np.array([p[0], p[1], down])
        elif isinstance(cmd, m.Land):
            actions.append((i, "land"))
            tr.start_ned_m = tr.carrot_ned_m.copy()
        # Arrive keeps the carrot where the previous command left it.

    def _done(self, i: int, t_s: float, p: np.ndarray, on_ground: bool) -> bool:
        tr, cmd = self._tracks[i], self._tracks[i].cmd
        elapsed_s = t_s - tr.t_start_s
        if isinstance(cmd, m.Takeoff):
            return not on_ground and abs(-p[2] - cmd.alt_m) <= TAKEOFF_ALT_TOL_M
        if isinstance(cmd, m.Goto):
            return cmd.speed_m_s * elapsed_s >= tr.length_m - cmd.speed_m_s * _TIME_EPS_S
        if isinstance(cmd, m.Hover | m.Wait):
            return elapsed_s >= cmd.duration_s - _TIME_EPS_S
        if isinstance(cmd, m.Land):
            return on_ground
        assert isinstance(cmd, m.Arrive)
        radius_m = self.arrive_radius_m if cmd.radius_m is None else cmd.radius_m
        dist_m = float(np.linalg.norm(p - tr.carrot_ned_m))
        if dist_m <= radius_m:
            return True
        if elapsed_s > cmd.timeout_s + _TIME_EPS_S:
            n, e, d = tr.carrot_ned_m
            raise _ArriveTimeout(i, f"arrive timeout: vehicle {self.sys_ids[i]} not within "
                                    f"{radius_m:g} m of (north {n:.2f}, east {e:.2f}, "
                                    f"alt {-d:.2f}) after {cmd.timeout_s:g} s "
                                    f"(distance {dist_m:.2f} m)")
        return False

    def _finish(self, i: int, p: np.ndarray, actions: list[tuple[int, str]]) -> None:
        tr = self._tracks[i]
        if isinstance(tr.cmd, m.Goto):
            tr.carrot_ned_m = tr.start_ned_m + tr.dir_ned * tr.length_m
        elif isinstance(tr.cmd, m.Land):
            actions.append((i, "disarm"))
            tr.airborne = False
            tr.carrot_ned_m = p.copy()
        tr.cmd = None

    def _fail(self, index: int, message: str, pos: np.ndarray) -> None:
        cmd = self._tracks[index].cmd
        assert cmd is not None
        self.error = MissionRuntimeError(self.mission.path, cmd.line, cmd.col, message)
        for tr, p in zip(self._tracks, pos, strict=True):
            tr.queue.clear()
            if isinstance(tr.cmd, m.Land):
                continue
            if tr.airborne:
                down = p[2] if isinstance(tr.cmd, m.Takeoff) else tr.carrot_ned_m[2]
                tr.carrot_ned_m = np.array([p[0], p[1], down])
            tr.cmd = None

    # -- guidance law ---------------------------------------------------------------------------
    def _guidance(self, t_s: float, pos: np.ndarray, actions: list[tuple[int, str]]) -> Guidance:
        n = len(self._tracks)
        carrot, v_carrot = np.empty((n, 3)), np.zeros((n, 3))
        mode, rate_d = np.full(n, _TRACK), np.zeros(n)
        phases: list[str] = []
        for i, tr in enumerate(self._tracks):
            phases.append(self._setpoint(tr, t_s, carrot[i], v_carrot[i]))
            if phases[-1] in ("takeoff", "land"):
                mode[i] = _RATE
                rate_d[i] = self._rate_d(tr, pos[i])
            elif phases[-1] == "ground":
                mode[i] = _GROUND
        err = carrot - pos
        vel = v_carrot.copy()
        vel[:, :2] += self.k_p_1_s * err[:, :2]
        speed_h = np.hypot(vel[:, 0], vel[:, 1])
        with np.errstate(divide="ignore", invalid="ignore"):
            scale = np.where(speed_h > self.s_max_m_s, self.s_max_m_s / speed_h, 1.0)
        vel[:, :2] *= scale[:, None]
        hold_d = np.clip(self.k_p_1_s * err[:, 2], -self.climb_speed_m_s, self.climb_speed_m_s)
        vel[:, 2] = np.where(mode == _RATE, rate_d, v_carrot[:, 2] + hold_d)
        vel[mode == _GROUND] = 0.0
        vel.setflags(write=False)
        carrot.setflags(write=False)
        done = (self.error is None and self._pc == len(self.mission.plan)
                and all(tr.cmd is None and not tr.queue for tr in self._tracks))
        return Guidance(vel, carrot, tuple(phases), tuple(actions), done,
                        None if self.error is None else str(self.error))

    def _setpoint(self, tr: _Track, t_s: float, carrot: np.ndarray, v_carrot: np.ndarray) -> str:
        """Fill this vehicle's carrot and carrot velocity at t_s; return its phase."""
        carrot[:] = tr.carrot_ned_m
        cmd = tr.cmd
        if not tr.airborne:
            return "ground"
        if isinstance(cmd, m.Goto):
            travelled_m = min(cmd.speed_m_s * (t_s - tr.t_start_s), tr.length_m)
            carrot[:] = tr.start_ned_m + tr.dir_ned * travelled_m
            if travelled_m < tr.length_m:
                v_carrot[:] = tr.dir_ned * cmd.speed_m_s
            return "goto"
        if isinstance(cmd, m.Land):
            descent_m = self._land_speed(cmd) * (t_s - tr.t_start_s)
            carrot[2] = min(tr.start_ned_m[2] + descent_m, 0.0)
            return "land"
        if cmd is None:
            return "hover" if self.error is not None else "idle"
        return {m.Takeoff: "takeoff", m.Arrive: "goto", m.Hover: "hover", m.Wait: "hover"}[
            type(cmd)]

    def _rate_d(self, tr: _Track, p: np.ndarray) -> float:
        """Vertical speed [m/s; down] of a takeoff (toward its altitude) or a land (down)."""
        if isinstance(tr.cmd, m.Land):
            return self._land_speed(tr.cmd)
        assert isinstance(tr.cmd, m.Takeoff)
        speed = self.climb_speed_m_s if tr.cmd.speed_m_s is None else tr.cmd.speed_m_s
        return float(np.sign(-tr.cmd.alt_m - p[2])) * speed

    def _land_speed(self, cmd: m.Land) -> float:
        return self.climb_speed_m_s if cmd.speed_m_s is None else cmd.speed_m_s
