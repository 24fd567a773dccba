"""Velocity consistency monitor: the vehicle's own velocity against the mocap-derived one.

The seed's flight tests 2-3 were wrecked by an autopilot that reported its own velocity wrongly (a
"self-velocity bug"); DRCA then steers with a wrong relative velocity. This monitor compares, per
vehicle and per tick, the velocity the vehicle reports (MAVLink LOCAL_POSITION_NED) with the
velocity estimated from mocap. While the vehicle moves (mocap speed above ``min_speed_m_s``), a
tick is *bad* when the error exceeds ``max_error_m_s`` and half the mocap speed (a sign flip,
swapped axes or a wrong frame all do). ``trip_after_s`` of consecutive bad ticks raises the alarm,
which latches until ``reset()``: within a second at the defaults.

The two velocities are measured at different times: a mocap frame delayed on its way (a loaded
host, a congested network) describes the vehicle as it was. ``slack_m_s`` widens the tolerance
by what the vehicle can have changed meanwhile (the caller gives acceleration x the time
between the two measurements), so that a vehicle that accelerates while its mocap frames come
late is not taken for a frozen or lying one.

A *frozen* body is caught too: commanded to move and reporting that it moves (both above
``min_speed_m_s``) while mocap says it stands still. A mocap system that keeps sending one pose
(a lost marker set, a stuck frame) is then a disagreement like any other. Pure numpy.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class VelocityMonitor:
    """Per-vehicle alarm state for N vehicles."""

    n_vehicles: int
    min_speed_m_s: float = 0.25
    max_error_m_s: float = 0.35
    trip_after_s: float = 0.4
    bad_for_s: np.ndarray = field(init=False)
    alarm: np.ndarray = field(init=False)
    """(N,) bool: latched alarm."""

    def __post_init__(self) -> None:
        self.bad_for_s = np.zeros(self.n_vehicles)
        self.alarm = np.zeros(self.n_vehicles, bool)

    def update(self, reported_vel_ne_m_s: np.ndarray, mocap_vel_ne_m_s: np.ndarray,
               valid: np.ndarray, dt_s: float,
               commanded_vel_ne_m_s: np.ndarray | None = None,
               slack_m_s: np.ndarray | None = None) -> np.ndarray:
        """Add one tick; returns the (N,) mask of alarms raised by this tick.

        reported_vel_ne_m_s, mocap_vel_ne_m_s: (N, 2) [m/s; NE]. valid: (N,) both are fresh.
        commanded_vel_ne_m_s: (N, 2) the velocity setpoint sent [m/s; NE]; with it, a body that
        mocap shows standing still while it is commanded to move and says it moves is checked.
        slack_m_s: (N,) added to the tolerance [m/s] (see the module docstring).
        """
        err = np.linalg.norm(reported_vel_ne_m_s - mocap_vel_ne_m_s, axis=1)
        speed = np.linalg.norm(mocap_vel_ne_m_s, axis=1)
        moving = valid & (speed > self.min_speed_m_s)
        if commanded_vel_ne_m_s is not None:
            commanded = np.linalg.norm(np.nan_to_num(commanded_vel_ne_m_s), axis=1)
            reported = np.linalg.norm(reported_vel_ne_m_s, axis=1)
            moving |= valid & (commanded > self.min_speed_m_s) \
                & (reported > self.min_speed_m_s)
        tolerance = np.maximum(self.max_error_m_s, 0.5 * speed)
        if slack_m_s is not None:
            tolerance = tolerance + slack_m_s
        bad = moving & (err > tolerance)
        good = moving & ~bad
        self.bad_for_s = np.where(bad, self.bad_for_s + dt_s, np.where(good, 0.0, self.bad_for_s))
        raised: np.ndarray = ~self.alarm & (self.bad_for_s >= self.trip_after_s)
        self.alarm |= raised
        return raised

    def reset(self, index: int) -> None:
        """Clear vehicle ``index``'s alarm (an operator acknowledged and fixed it)."""
        self.alarm[index] = False
        self.bad_for_s[index] = 0.0
