"""The whole fleet's physics, vectorized: guidance rows -> dynamics Command -> step_quad.

Each vehicle's state machine (vehicle.py) publishes a *guidance* row of GUIDANCE_WIDTH floats,
NaN meaning "not used":

    [0:3] position target [m; NED]   -> P control (gain KP) plus the velocity row as feed-forward
    [3:6] velocity target [m/s; NED]
    [6:9] acceleration target [m/s^2; NED] (overrides the velocity loop per axis, dynamics.py)
    [9]   yaw target [rad, clockwise from north]; [10] yaw rate target [rad/s]
    [11]  climb scale [0..1]: upward velocity commands are multiplied by it (PX4's takeoff ramp)

Vehicles may fly different QuadParams (realistic flavours): they are stepped in groups. A
realistic PX4 also passes part of each velocity target through a slow lag (``tails``).

No I/O, no clock. Arrays: rows are vehicles.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from drca_common.dynamics import GRAVITY_M_S2, Command, QuadParams, QuadState, set_armed, step_quad

if TYPE_CHECKING:
    from sitl_mock.flavour import Realism

GUIDANCE_WIDTH = 12

KP_XY_1_S = 1.0
"""Position-hold gain, horizontal [1/s]. A hold point v/KP ahead keeps the velocity continuous."""
KP_Z_1_S = 1.5
"""Position-hold gain, vertical [1/s]."""
YAW_RATE_MAX_RAD_S = math.radians(60.0)
"""Yaw slew limit towards a yaw target [rad/s]."""
DEFAULT_QUAD = QuadParams()
MAX_SUBSTEP_S = 0.02
"""Longer steps (overrun ticks) are split into substeps of at most this."""


def idle_guidance() -> list[float]:
    """A row that commands nothing (zero velocity, keep yaw)."""
    return [math.nan] * GUIDANCE_WIDTH


def command_from_guidance(pos_ned_m: np.ndarray, guidance: np.ndarray) -> Command:
    """Dynamics command for (N, 3) positions and (N, GUIDANCE_WIDTH) guidance rows."""
    pos_t, vel_t, acc_t = guidance[:, 0:3], guidance[:, 3:6], guidance[:, 6:9]
    kp = np.array([KP_XY_1_S, KP_XY_1_S, KP_Z_1_S])
    has_pos = np.isfinite(pos_t)
    with np.errstate(invalid="ignore"):
        p_term = kp * (np.where(has_pos, pos_t, 0.0) - pos_ned_m)
    vel = np.where(has_pos, p_term + np.nan_to_num(vel_t, nan=0.0), vel_t)
    climb = guidance[:, 11]
    if np.isfinite(climb).any():
        vz = np.nan_to_num(vel[:, 2])
        vel[:, 2] = np.where(np.isfinite(climb), np.where(vz < 0.0, vz * climb, vz), vel[:, 2])
    return Command(vel_ned_m_s=vel, acc_ned_m_s2=acc_t)


def wrap_pi(angle_rad: np.ndarray) -> np.ndarray:
    """Angles wrapped to [-pi, pi)."""
    return (angle_rad + math.pi) % (2.0 * math.pi) - math.pi


def yaw_rate(yaw_rad: np.ndarray, guidance: np.ndarray) -> np.ndarray:
    """(N,) yaw rate [rad/s]: the rate target, else a slew to the yaw target, else 0."""
    rate_sp, yaw_sp = guidance[:, 10], guidance[:, 9]
    err = wrap_pi(np.nan_to_num(yaw_sp, nan=0.0) - yaw_rad)
    slew = np.clip(3.0 * err, -YAW_RATE_MAX_RAD_S, YAW_RATE_MAX_RAD_S)
    rate = np.where(np.isfinite(yaw_sp), slew, 0.0)
    return np.where(np.isfinite(rate_sp), rate_sp, rate)


def tilt_from_accel(acc_ned_m_s2: np.ndarray, yaw_rad: np.ndarray
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(roll, pitch) [rad] that produce the achieved acceleration, and thrust / (m g).

    Thrust points along -body z, so forward acceleration needs nose down (negative pitch) and
    acceleration to the right needs right wing down (positive roll).
    """
    a = acc_ned_m_s2
    c, s = np.cos(yaw_rad), np.sin(yaw_rad)
    fwd = c * a[:, 0] + s * a[:, 1]
    right = -s * a[:, 0] + c * a[:, 1]
    lift = GRAVITY_M_S2 - a[:, 2]
    thrust = np.sqrt(a[:, 0] ** 2 + a[:, 1] ** 2 + lift ** 2) / GRAVITY_M_S2
    return np.arctan2(right, lift), -np.arctan2(fwd, lift), thrust


class Fleet:
    """N quadrotors stepped together (owns the QuadState, yaw and derived attitude).

    ``params``: one QuadParams for all, or one per vehicle; ``tails``: per vehicle (fraction,
    tau_s) of the velocity target that lags (0 = none).
    """

    def __init__(self, start_ned_m: np.ndarray,
                 params: QuadParams | Sequence[QuadParams] = DEFAULT_QUAD,
                 tails: Sequence[tuple[float, float]] | None = None) -> None:
        self.state = QuadState.at_rest(np.asarray(start_ned_m, dtype=float))
        n = self.state.pos_ned_m.shape[0]
        per = [params] * n if isinstance(params, QuadParams) else list(params)
        self.params = per[0]
        self.groups = [(np.flatnonzero([p == q for p in per]), q)
                       for q in dict.fromkeys(per)]
        """(vehicle indices, QuadParams) stepped together."""
        tails = list(tails) if tails is not None else [(0.0, 1.0)] * n
        self.tail_fraction = np.array([t[0] for t in tails], dtype=float)
        self.tail_tau_s = np.array([t[1] for t in tails], dtype=float)
        self._tail_vel = np.zeros((n, 2))
        self.yaw_rad = np.zeros(n)
        self.yaw_rate_rad_s = np.zeros(n)
        self.roll_rad = np.zeros(n)
        self.pitch_rad = np.zeros(n)
        self.thrust_ratio = np.zeros(n)

    def _tailed(self, guidance: np.ndarray, h: float) -> np.ndarray:
        """Guidance whose velocity targets pass partly (tail_fraction) through a lag."""
        if not self.tail_fraction.any():
            return guidance
        vel_t = guidance[:, 3:5]  # horizontal only (the measured step)
        finite = np.isfinite(vel_t)
        gain = (1.0 - np.exp(-h / self.tail_tau_s))[:, None]
        self._tail_vel = np.where(finite, self._tail_vel + (np.nan_to_num(vel_t) - self._tail_vel)
                                  * gain, self.state.vel_ned_m_s[:, :2])
        k = self.tail_fraction[:, None]
        out = guidance.copy()
        out[:, 3:5] = np.where(finite, (1.0 - k) * vel_t + k * self._tail_vel, vel_t)
        return out

    def _step_groups(self, command: Command, h: float) -> QuadState:
        if len(self.groups) == 1:
            return step_quad(self.state, command, h, self.groups[0][1])
        s = self.state
        pos, vel, acc = s.pos_ned_m.copy(), s.vel_ned_m_s.copy(), s.acc_ned_m_s2.copy()
        ground = s.on_ground.copy()
        for idx, params in self.groups:
            sub = QuadState(s.pos_ned_m[idx], s.vel_ned_m_s[idx], s.acc_ned_m_s2[idx],
                            s.armed[idx], s.on_ground[idx])
            acc_sp = None if command.acc_ned_m_s2 is None else command.acc_ned_m_s2[idx]
            out = step_quad(sub, Command(command.vel_ned_m_s[idx], acc_sp), h, params)
            pos[idx], vel[idx], acc[idx] = out.pos_ned_m, out.vel_ned_m_s, out.acc_ned_m_s2
            ground[idx] = out.on_ground
        return QuadState(pos, vel, acc, s.armed, ground)

    @property
    def n(self) -> int:
        """Number of vehicles."""
        return int(self.yaw_rad.shape[0])

    def step(self, guidance: np.ndarray, armed: np.ndarray, dt_s: float) -> None:
        """Advance by dt_s with (N, GUIDANCE_WIDTH) guidance and (N,) armed flags."""
        if dt_s <= 0.0:
            return
        self.state = set_armed(self.state, armed)
        substeps = max(1, math.ceil(dt_s / MAX_SUBSTEP_S - 1e-9))
        h = dt_s / substeps
        for _ in range(substeps):
            flying = self.state.armed & ~self.state.on_ground
            self.yaw_rate_rad_s = np.where(flying, yaw_rate(self.yaw_rad, guidance), 0.0)
            self.yaw_rad = wrap_pi(self.yaw_rad + self.yaw_rate_rad_s * h)
            command = command_from_guidance(self.state.pos_ned_m, self._tailed(guidance, h))
            self.state = self._step_groups(command, h)
        self.roll_rad, self.pitch_rad, thrust = tilt_from_accel(self.state.acc_ned_m_s2,
                                                                self.yaw_rad)
        self.thrust_ratio = np.where(self.state.armed & ~self.state.on_ground, thrust, 0.0)


def fleet_for(reals: Sequence[Realism | None], start_ned_m: Sequence[Sequence[float]],
              ideal_params: QuadParams = DEFAULT_QUAD) -> Fleet:
    """The Fleet of vehicles with these Realism tables (None: --ideal, flies ``ideal_params``);
    a realistic one flies its autopilot's measured response (Realism.quad and tail)."""
    params = [ideal_params if r is None else r.quad for r in reals]
    tails = [(0.0, 1.0) if r is None else (r.tail_fraction, r.tail_tau_s) for r in reals]
    return Fleet(np.array(start_ned_m, dtype=float), params, tails)
