"""Study metrics of one run, accumulated tick by tick (an observer of the lockstep run).

Definitions (docs/studies.md). "Goal vehicles" are those with a goto; vehicle i's goal is its
first goto's waypoint, its goto starts at the first tick in phase "goto" (position there: s_i),
and T_i = |goal_i - s_i| / speed_i is its straight-line time at the commanded speed.

* arrival: the first tick, after the goto started, with the vehicle within ARRIVE_RADIUS_M of its
  goal (horizontal distance); the arrival time is measured from the goto start.
* liveness: the share of goal vehicles that arrived within 2 T_i (``arrived_2x``) and 6 T_i
  (``arrived_6x``).
* deadlocks: goal vehicles that, at the end of the run, are farther than ARRIVE_RADIUS_M from their
  goal and have been slower than DEADLOCK_SPEED_M_S for more than DEADLOCK_HOLD_S.
* time ratio: arrival time / T_i, mean over the arrived vehicles (1.0 plus the tracker's lag when
  nothing is in the way).
* extra path: horizontal path flown from goto start to arrival / (|goal_i - s_i| - ARRIVE_RADIUS_M)
  - 1 (the shortest path ends on the arrival circle), mean over the arrived vehicles.
* control effort: the integral of the achieved horizontal acceleration magnitude of the vehicle
  model over the whole run, |a_h| dt summed per tick [m/s] (a "delta-v"), mean over all vehicles.
  Flying one straight goto costs about 2 speed (speed up, slow down); the rest is avoidance.
* lateral deviation: the largest offset to the left and to the right of each goal vehicle's
  straight line s_i -> goal_i [m], maximum over the goal vehicles, until arrival.
* reaction range: the distance to the nearest other airborne vehicle when the goal vehicle first
  strays more than REACTION_OFFSET_M from its straight line [m], mean over the vehicles that
  strayed (how early avoidance starts).
* wrong side: goal vehicles whose closest approach to another vehicle (within the search radius,
  gamma) had that vehicle on their own left, i.e. they passed it on its right. With
  all-turn-left every pass should leave the other vehicle on the right.
* reversals: sign changes of the achieved acceleration across the straight line (with hysteresis
  REVERSAL_ACC_M_S2), from goto start to arrival, mean over the goal vehicles: a clean avoidance
  is 2 or 3; oscillation shows as many more.

Arrays: rows are vehicles; (N, 2) arrays are (north, east).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gcs.core.neighbors import pairs_within
from gcs.mission import Goto, Mission
from gcs.sim.lockstep import TickSample

ARRIVE_RADIUS_M = 0.3
"""Arrival radius [m] (the mission executor's default arrive radius)."""
DEADLOCK_SPEED_M_S = 0.05
DEADLOCK_HOLD_S = 5.0
REVERSAL_ACC_M_S2 = 0.5
REACTION_OFFSET_M = 0.1
LEFT_NE = np.array([[0.0, 1.0], [-1.0, 0.0]])  # counter-clockwise seen from above, (north, east)

METRIC_NAMES = ("arrived_2x", "arrived_6x", "deadlocks", "time_ratio", "extra_path",
                "effort_m_s", "lateral_left_m", "lateral_right_m", "reaction_range_m",
                "wrong_side", "reversals")


@dataclass(frozen=True, slots=True)
class Goals:
    """Goal of every vehicle of a mission."""

    goal_ne_m: np.ndarray
    """(N, 2) first goto waypoint, NaN for vehicles without a goto [m; NE]."""
    speed_m_s: np.ndarray
    """(N,) its commanded speed, NaN without a goto [m/s]."""

    @property
    def has_goal(self) -> np.ndarray:
        has: np.ndarray = np.isfinite(self.speed_m_s)
        return has


def goals_of(mission: Mission) -> Goals:
    """Each vehicle's first goto (waypoint and speed)."""
    goal = np.full((len(mission.vehicles), 2), np.nan)
    speed = np.full(len(mission.vehicles), np.nan)
    for i, decl in enumerate(mission.vehicles):
        gotos = [c for c in mission.commands_for(decl.sys_id) if isinstance(c, Goto)]
        if gotos:
            goal[i] = gotos[0].north_m, gotos[0].east_m
            speed[i] = gotos[0].speed_m_s
    return Goals(goal, speed)


class StudyRecorder:
    """Lockstep observer accumulating the metrics above, plus a decimated trace for plots."""

    def __init__(self, goals: Goals, tick_s: float, *, radius_m: float = 6.0,
                 trace_every: int = 5) -> None:
        n = len(goals.speed_m_s)
        self.goals, self.tick_s, self.trace_every = goals, tick_s, trace_every
        self.radius_m = radius_m
        """Search radius of the closest-approach and reaction-range metrics (gamma) [m]."""
        self.closest_m = np.full(n, np.inf)
        self.closest_side = np.zeros(n)
        """Sign of h x r at closest approach: > 0 the other vehicle on the right, < 0 left."""
        self.reaction_range_m = np.full(n, np.nan)
        self.t_goto_s = np.full(n, np.nan)
        self.start_ne_m = np.full((n, 2), np.nan)
        self.t_arrive_s = np.full(n, np.nan)
        self.path_m = np.zeros(n)
        self.effort_m_s = np.zeros(n)
        self.lateral_left_m = np.zeros(n)
        self.lateral_right_m = np.zeros(n)
        self.reversals = np.zeros(n, int)
        self._acc_sign = np.zeros(n, np.int8)
        self._last_moving_s = np.full(n, -np.inf)
        self._prev_ne_m: np.ndarray | None = None
        self.t_end_s = 0.0
        self.end_ne_m = np.full((n, 2), np.nan)
        self.trace: list[np.ndarray] = []
        """(N, 2) float32 positions every ``trace_every`` ticks, NaN where not airborne [m]."""
        self._ticks = 0

    def __call__(self, sample: TickSample) -> None:
        in_goto = np.array([phase == "goto" for phase in sample.phase], dtype=bool)
        self.update(sample.t_s, sample.pos_ned_m[:, :2], sample.vel_ned_m_s[:, :2],
                    sample.acc_ned_m_s2[:, :2], sample.present, in_goto)

    def update(self, t_s: float, pos_ne_m: np.ndarray, vel_ne_m_s: np.ndarray,
               acc_ne_m_s2: np.ndarray, present: np.ndarray, in_goto: np.ndarray) -> None:
        """Add one tick: (N, 2) position, velocity, achieved acceleration; (N,) bool masks."""
        has_goal = self.goals.has_goal
        starting = in_goto & has_goal & np.isnan(self.t_goto_s)
        self.t_goto_s[starting] = t_s
        self.start_ne_m[starting] = pos_ne_m[starting]
        flying = np.isfinite(self.t_goto_s) & np.isnan(self.t_arrive_s)
        if self._prev_ne_m is not None:
            step = np.linalg.norm(pos_ne_m - self._prev_ne_m, axis=1)
            self.path_m += np.where(flying & ~starting, step, 0.0)
        self._prev_ne_m = np.array(pos_ne_m, dtype=float)
        self.effort_m_s += np.where(present, np.linalg.norm(acc_ne_m_s2, axis=1), 0.0) * self.tick_s
        offset = self._lateral(pos_ne_m, acc_ne_m_s2, flying)
        self._encounters(pos_ne_m, vel_ne_m_s, present, flying, offset)
        dist = np.linalg.norm(pos_ne_m - self.goals.goal_ne_m, axis=1)
        with np.errstate(invalid="ignore"):
            arrived = flying & (dist <= ARRIVE_RADIUS_M)
        self.t_arrive_s[arrived] = t_s
        moving = np.linalg.norm(vel_ne_m_s, axis=1) >= DEADLOCK_SPEED_M_S
        self._last_moving_s[moving] = t_s
        self.t_end_s = t_s
        self.end_ne_m = self._prev_ne_m
        if self._ticks % self.trace_every == 0:
            self.trace.append(np.where(present[:, None], pos_ne_m, np.nan).astype(np.float32))
        self._ticks += 1

    def _encounters(self, pos_ne_m: np.ndarray, vel_ne_m_s: np.ndarray, present: np.ndarray,
                    flying: np.ndarray, offset_m: np.ndarray) -> None:
        """Closest approach (and its side) and reaction range, over pairs within radius_m."""
        i_idx, j_idx = pairs_within(pos_ne_m, self.radius_m, present)
        rel = pos_ne_m[j_idx] - pos_ne_m[i_idx]
        dist = np.linalg.norm(rel, axis=1)
        nearest = np.full(len(pos_ne_m), np.inf)
        np.minimum.at(nearest, i_idx, dist)
        is_min = dist <= nearest[i_idx]
        side = np.zeros(len(pos_ne_m))
        vel = vel_ne_m_s[i_idx[is_min]]
        side[i_idx[is_min]] = vel[:, 0] * rel[is_min, 1] - vel[:, 1] * rel[is_min, 0]
        closer = flying & (nearest < self.closest_m)
        self.closest_m = np.where(closer, nearest, self.closest_m)
        self.closest_side = np.where(closer, side, self.closest_side)
        strays = flying & np.isnan(self.reaction_range_m) & (np.abs(offset_m) > REACTION_OFFSET_M)
        self.reaction_range_m[strays] = nearest[strays]

    def _lateral(self, pos_ne_m: np.ndarray, acc_ne_m_s2: np.ndarray,
                 flying: np.ndarray) -> np.ndarray:
        """Update deviations and reversals; returns the signed offsets (left > 0) [m]."""
        line = self.goals.goal_ne_m - self.start_ne_m
        norm = np.linalg.norm(line, axis=1, keepdims=True)
        with np.errstate(invalid="ignore", divide="ignore"):
            left = np.where(norm > 0, line / norm, 0.0) @ LEFT_NE.T
        offset = np.where(flying, ((pos_ne_m - self.start_ne_m) * left).sum(1), 0.0)
        self.lateral_left_m = np.maximum(self.lateral_left_m, offset)
        self.lateral_right_m = np.maximum(self.lateral_right_m, -offset)
        a_perp = np.where(flying, (acc_ne_m_s2 * left).sum(1), 0.0)
        sign = np.where(np.abs(a_perp) > REVERSAL_ACC_M_S2, np.sign(a_perp), 0).astype(np.int8)
        flip = (sign != 0) & (self._acc_sign != 0) & (sign != self._acc_sign)
        self.reversals += flip
        self._acc_sign = np.where(sign != 0, sign, self._acc_sign)
        return offset

    def straight_line_times_s(self) -> np.ndarray:
        """(N,) T_i from the recorded goto starts [s]; NaN for vehicles without a goal."""
        dist = np.linalg.norm(self.goals.goal_ne_m - self.start_ne_m, axis=1)
        times_s: np.ndarray = dist / self.goals.speed_m_s
        return times_s

    def result(self) -> dict[str, float]:
        """The metrics of METRIC_NAMES (NaN where undefined, e.g. nobody arrived)."""
        has_goal = self.goals.has_goal
        t_line = self.straight_line_times_s()
        elapsed = self.t_arrive_s - self.t_goto_s
        with np.errstate(invalid="ignore", divide="ignore"):
            in_2x = np.where(has_goal, elapsed <= 2.0 * t_line, False)
            in_6x = np.where(has_goal, elapsed <= 6.0 * t_line, False)
            dist_end = np.linalg.norm(self.end_ne_m - self.goals.goal_ne_m, axis=1)
            stuck = has_goal & np.isfinite(self.t_goto_s) & ~(dist_end <= ARRIVE_RADIUS_M)
            straight = np.linalg.norm(self.goals.goal_ne_m - self.start_ne_m, axis=1)
            extra = self.path_m / np.maximum(straight - ARRIVE_RADIUS_M, 1e-9) - 1.0
        dead = stuck & (self.t_end_s - self._last_moving_s > DEADLOCK_HOLD_S)
        done = has_goal & np.isfinite(self.t_arrive_s)
        n_goal = int(has_goal.sum())
        return {
            "arrived_2x": float(in_2x.sum() / n_goal) if n_goal else np.nan,
            "arrived_6x": float(in_6x.sum() / n_goal) if n_goal else np.nan,
            "deadlocks": int(dead.sum()),
            "time_ratio": _mean(elapsed[done] / t_line[done]),
            "extra_path": _mean(extra[done]),
            "effort_m_s": _mean(self.effort_m_s),
            "lateral_left_m": _max(self.lateral_left_m[has_goal]),
            "lateral_right_m": _max(self.lateral_right_m[has_goal]),
            "reaction_range_m": _mean(self.reaction_range_m[has_goal & np.isfinite(
                self.reaction_range_m)]),
            "wrong_side": int((has_goal & np.isfinite(self.closest_m)
                               & (self.closest_side < 0)).sum()),
            "reversals": _mean(self.reversals[has_goal].astype(float)),
        }

    def trace_array(self) -> np.ndarray:
        """(K, N, 2) the decimated trace [m; NE]."""
        n = len(self.goals.speed_m_s)
        return np.stack(self.trace) if self.trace else np.empty((0, n, 2), np.float32)


def _mean(values: np.ndarray) -> float:
    return float(values.mean()) if values.size else float("nan")


def _max(values: np.ndarray) -> float:
    return float(values.max()) + 0.0 if values.size else float("nan")  # + 0.0: no "-0.0"
