"""Vehicle models, pure and vectorized over N vehicles: ``step(state, command, dt_s) -> state``.

* Quadrotor: a velocity-tracking inner loop (first order, time constant per axis) whose
  acceleration demand is limited by the maximum bank angle (30 degrees: g tan 30 = 5.6638 m/s^2)
  and passes through a first-order tilt lag and, optionally, a horizontal jerk limit; a
  vertical axis with ground contact, takeoff and landing. Acceleration setpoints bypass the
  velocity loop per axis. docs/vehicle_model.md justifies the defaults.
* Double integrator: ideal x'' = u, the model of the thesis's theorems.

No I/O and no clock: time only enters as ``dt_s``. Arrays: rows are vehicles, (N, 3) is NED.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from gcs.core.params import GRAVITY_M_S2 as GRAVITY_M_S2  # re-exported


@dataclass(frozen=True, slots=True)
class QuadParams:
    """Quadrotor model parameters (SI)."""

    tau_vel_xy_s: float = 0.25
    """Horizontal velocity-loop time constant [s]."""
    tau_vel_z_s: float = 0.25
    """Vertical velocity-loop time constant [s] (PX4 MPC_Z_VEL_P_ACC 4.0 -> 0.25 s)."""
    tau_tilt_s: float = 0.08
    """Lag from acceleration demand to achieved acceleration (attitude loop) [s]."""
    max_bank_deg: float = 30.0
    """Maximum bank angle; horizontal acceleration <= g tan(bank) [deg]."""
    max_speed_xy_m_s: float = 3.0
    """Autopilot's horizontal speed limit on setpoints [m/s]."""
    max_climb_m_s: float = 1.5
    """Maximum climb rate [m/s]."""
    max_descent_m_s: float = 1.0
    """Maximum descent rate [m/s]."""
    max_accel_z_m_s2: float = 4.0
    """Vertical acceleration limit [m/s^2]."""
    max_jerk_xy_m_s3: float = math.inf
    """Limit on the change of the achieved horizontal acceleration [m/s^3] (ArduCopter
    PSC_JERK_XY, PX4 MPC_JERK_MAX); inf: no limit (the tilt lag alone)."""

    @property
    def max_accel_xy_m_s2(self) -> float:
        """g tan(max bank) [m/s^2]."""
        return GRAVITY_M_S2 * math.tan(math.radians(self.max_bank_deg))


@dataclass(frozen=True, slots=True)
class QuadState:
    """State of N quadrotors."""

    pos_ned_m: np.ndarray
    """(N, 3) position [m; NED], ground at down = 0."""
    vel_ned_m_s: np.ndarray
    """(N, 3) velocity [m/s; NED]."""
    acc_ned_m_s2: np.ndarray
    """(N, 3) achieved acceleration [m/s^2; NED]."""
    armed: np.ndarray
    """(N,) bool: motors running."""
    on_ground: np.ndarray
    """(N,) bool: resting on the ground."""

    @staticmethod
    def at_rest(pos_ned_m: np.ndarray) -> QuadState:
        """Disarmed vehicles at the given (N, 3) positions, on the ground where down >= 0."""
        pos = np.array(pos_ned_m, dtype=float)
        n = pos.shape[0]
        return QuadState(pos, np.zeros((n, 3)), np.zeros((n, 3)), np.zeros(n, bool),
                         pos[:, 2] >= 0.0)


@dataclass(frozen=True, slots=True)
class Command:
    """Setpoints for N vehicles. NaN in a velocity axis means "hold 0" for that axis."""

    vel_ned_m_s: np.ndarray
    """(N, 3) velocity setpoint [m/s; NED]."""
    acc_ned_m_s2: np.ndarray | None = None
    """(N, 3) acceleration setpoint [m/s^2; NED]; where finite it overrides the velocity loop."""

    @staticmethod
    def hold(n: int) -> Command:
        """Zero velocity for N vehicles."""
        return Command(np.zeros((n, 3)))


def step_quad(state: QuadState, command: Command, dt_s: float,
              params: QuadParams = QuadParams()) -> QuadState:
    """Advance N quadrotors by dt_s. Inputs are not modified."""
    vel_sp = np.nan_to_num(np.asarray(command.vel_ned_m_s, dtype=float), nan=0.0)
    speed_xy = np.linalg.norm(vel_sp[:, :2], axis=1, keepdims=True)
    vel_sp[:, :2] *= np.minimum(1.0, params.max_speed_xy_m_s / np.maximum(speed_xy, 1e-12))
    vel_sp[:, 2] = np.clip(vel_sp[:, 2], -params.max_climb_m_s, params.max_descent_m_s)

    demand = np.empty_like(vel_sp)
    demand[:, :2] = (vel_sp[:, :2] - state.vel_ned_m_s[:, :2]) / params.tau_vel_xy_s
    demand[:, 2] = (vel_sp[:, 2] - state.vel_ned_m_s[:, 2]) / params.tau_vel_z_s
    if command.acc_ned_m_s2 is not None:
        acc_sp = np.asarray(command.acc_ned_m_s2, dtype=float)
        demand = np.where(np.isfinite(acc_sp), acc_sp, demand)
    a_xy = np.linalg.norm(demand[:, :2], axis=1, keepdims=True)
    demand[:, :2] *= np.minimum(1.0, params.max_accel_xy_m_s2 / np.maximum(a_xy, 1e-12))
    demand[:, 2] = np.clip(demand[:, 2], -params.max_accel_z_m_s2, params.max_accel_z_m_s2)

    lag = 1.0 - math.exp(-dt_s / params.tau_tilt_s)
    acc = state.acc_ned_m_s2 + (demand - state.acc_ned_m_s2) * lag
    if math.isfinite(params.max_jerk_xy_m_s3):
        d_xy = acc[:, :2] - state.acc_ned_m_s2[:, :2]
        d_norm = np.linalg.norm(d_xy, axis=1, keepdims=True)
        limit = params.max_jerk_xy_m_s3 * dt_s
        acc[:, :2] = state.acc_ned_m_s2[:, :2] + d_xy * np.minimum(
            1.0, limit / np.maximum(d_norm, 1e-12))
    armed = state.armed
    # Disarmed: no thrust; airborne vehicles fall, grounded ones stay put.
    acc = np.where(armed[:, None], acc, np.array([0.0, 0.0, GRAVITY_M_S2]))
    # On the ground, only an upward demand lifts the vehicle off.
    lifting = armed & state.on_ground & (acc[:, 2] < 0)
    resting = state.on_ground & ~lifting
    acc = np.where(resting[:, None], 0.0, acc)

    vel = state.vel_ned_m_s + acc * dt_s
    pos = state.pos_ned_m + 0.5 * (state.vel_ned_m_s + vel) * dt_s
    vel = np.where(resting[:, None], 0.0, vel)
    touched = (pos[:, 2] >= 0.0) & ~lifting
    pos[:, 2] = np.where(touched, 0.0, pos[:, 2])
    vel = np.where(touched[:, None], 0.0, vel)
    acc = np.where(touched[:, None], 0.0, acc)
    return replace(state, pos_ned_m=pos, vel_ned_m_s=vel, acc_ned_m_s2=acc,
                   on_ground=touched | resting)


def set_armed(state: QuadState, armed: np.ndarray) -> QuadState:
    """The same state with a new (N,) armed mask."""
    return replace(state, armed=np.asarray(armed, bool).copy())


@dataclass(frozen=True, slots=True)
class PointState:
    """N ideal double integrators."""

    pos_m: np.ndarray
    """(N, D) position [m]."""
    vel_m_s: np.ndarray
    """(N, D) velocity [m/s]."""


def step_double_integrator(state: PointState, acc_m_s2: np.ndarray, dt_s: float) -> PointState:
    """Exact step of x'' = u with u constant over dt_s."""
    acc = np.asarray(acc_m_s2, dtype=float)
    pos = state.pos_m + state.vel_m_s * dt_s + 0.5 * acc * dt_s * dt_s
    return PointState(pos, state.vel_m_s + acc * dt_s)
