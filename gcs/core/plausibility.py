"""What a measured vehicle state may be: the gate every sample passes before it reaches state.

A sample (one vehicle's position and velocity, from mocap or its own telemetry) is *plausible*
when every component is finite, the position lies inside the plausible volume, the speed is
below what a multirotor of the lab can fly, and (where a last accepted sample exists) the
position has not jumped farther than that speed allows in the time between the two. Anything
else is hostile or broken input: the sample is dropped and counted, never folded into state
(docs/daemon.md, "Input validation"). Pure numpy; arrays are (N, 3) NED, rows are vehicles.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True, slots=True)
class Plausibility:
    """Limits of a physically possible sample (defaults: an indoor or field multirotor lab)."""

    horizontal_m: float = 1000.0
    """|north|, |east| of the fleet frame's origin at most this [m]."""
    up_min_m: float = -5.0
    """Height above the fleet frame's origin at least this (a little below ground) [m]."""
    up_max_m: float = 500.0
    """Height above the fleet frame's origin at most this [m]."""
    max_speed_m_s: float = 30.0
    """Speed of any sample at most this; also bounds the jump between two samples [m/s]."""
    jump_slack_m: float = 0.5
    """Jump allowed on top of max_speed * dt (noise, a mocap marker swap) [m]."""

    def __post_init__(self) -> None:
        values = (self.horizontal_m, self.up_min_m, self.up_max_m, self.max_speed_m_s,
                  self.jump_slack_m)
        if not all(np.isfinite(values)):
            raise ValueError("plausibility limits must be finite")
        if self.horizontal_m <= 0 or self.max_speed_m_s <= 0 or self.jump_slack_m < 0:
            raise ValueError("plausibility: horizontal_m and max_speed_m_s must be > 0, "
                             "jump_slack_m >= 0")
        if not self.up_min_m < self.up_max_m:
            raise ValueError("plausibility: up_min_m must be < up_max_m")

    def limits(self) -> np.ndarray:
        """(horizontal_m, up_min_m, up_max_m, max_speed_m_s, jump_slack_m): the compiled
        gates' argument (gcs/kernels/fusion_numba.py, mocap_numba.py)."""
        return np.array([self.horizontal_m, self.up_min_m, self.up_max_m, self.max_speed_m_s,
                         self.jump_slack_m])

    def position_ok(self, pos_ned_m: np.ndarray) -> np.ndarray:
        """(N,) bool: finite and inside the plausible volume."""
        pos = np.asarray(pos_ned_m, dtype=float)
        with np.errstate(invalid="ignore", over="ignore"):
            inside = (np.abs(pos[:, :2]) <= self.horizontal_m).all(axis=1) \
                & (-pos[:, 2] >= self.up_min_m) & (-pos[:, 2] <= self.up_max_m)
        return np.asarray(np.isfinite(pos).all(axis=1) & inside)

    def velocity_ok(self, vel_ned_m_s: np.ndarray) -> np.ndarray:
        """(N,) bool: finite and no faster than max_speed_m_s."""
        vel = np.asarray(vel_ned_m_s, dtype=float)
        finite = np.isfinite(vel).all(axis=1)
        with np.errstate(over="ignore"):       # 1e200 m/s is finite, its square is not
            speed = np.linalg.norm(np.where(finite[:, None], vel, 0.0), axis=1)
        return np.asarray(finite & (speed <= self.max_speed_m_s))

    def jump_ok(self, pos_ned_m: np.ndarray, last_pos_ned_m: np.ndarray,
                dt_s: np.ndarray) -> np.ndarray:
        """(N,) bool: no farther from the last accepted position than the speed limit allows.

        Rows without a last accepted position (NaN) or with dt_s = inf pass: nothing to compare.
        """
        pos = np.asarray(pos_ned_m, dtype=float)
        last = np.asarray(last_pos_ned_m, dtype=float)
        dt = np.asarray(dt_s, dtype=float)
        known = np.isfinite(last).all(axis=1) & np.isfinite(dt)
        with np.errstate(over="ignore", invalid="ignore"):
            dist = np.linalg.norm(np.where(known[:, None], pos - last, 0.0), axis=1)
        allowed = self.max_speed_m_s * np.where(known, np.abs(dt), 0.0) + self.jump_slack_m
        return np.asarray(~known | (dist <= allowed))

    def sample_ok(self, pos_ned_m: np.ndarray, vel_ned_m_s: np.ndarray) -> np.ndarray:
        """(N,) bool: position and velocity both plausible."""
        return np.asarray(self.position_ok(pos_ned_m) & self.velocity_ok(vel_ned_m_s))
