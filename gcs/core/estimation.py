"""Velocity from positions: an alpha-beta filter per mocap rigid body, and each vehicle's bias
between its reported velocity and its reported position's rate (:class:`VelocityBias`).

The filter: each update uses the real frame-to-frame dt of that body (frames can be dropped, so
dt varies). Gains follow the critically damped choice beta = alpha^2 / (2 - alpha). With alpha =
0.3 at 100 Hz the velocity noise is a small fraction of a finite difference's
(tests/unit/test_daemon_parts.py measures it) at the cost of a lag of a few frames. A body
unseen for longer than ``reset_after_s`` starts again from its next position with zero velocity.
Pure numpy; time enters as arguments. Arrays: rows are bodies, (N, 3) NED.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass
class AlphaBetaFilter:
    """Position and velocity estimates of N bodies."""

    n_bodies: int
    alpha: float = 0.3
    beta: float | None = None
    """Velocity gain; default alpha^2 / (2 - alpha) (critically damped)."""
    reset_after_s: float = 0.5
    min_dt_s: float = 1e-3
    """A measurement closer than this to the previous one is ignored (no mocap system runs
    faster than 1 kHz; a frame 1 µs after the last one would turn noise into km/s)."""

    def __post_init__(self) -> None:
        if not 0 < self.alpha <= 1:
            raise ValueError(f"alpha must be in (0, 1], got {self.alpha}")
        if self.beta is None:
            self.beta = self.alpha**2 / (2 - self.alpha)
        self.pos_m = np.zeros((self.n_bodies, 3))
        self.vel_m_s = np.zeros((self.n_bodies, 3))
        self.t_s = np.full(self.n_bodies, -np.inf)
        """Time of each body's last measurement [s]; -inf before the first."""

    @property
    def initialized(self) -> np.ndarray:
        return np.asarray(np.isfinite(self.t_s))

    def update(self, index: np.ndarray, pos_m: np.ndarray, t_s: float) -> None:
        """Fold in measurements ``pos_m`` (K, 3) of bodies ``index`` (K,) taken at ``t_s``."""
        index = np.asarray(index, dtype=np.int64)
        if index.size == 0:
            return
        z = np.asarray(pos_m, dtype=float)
        dt = t_s - self.t_s[index]
        fresh = np.isfinite(dt) & (dt >= self.min_dt_s) & (dt <= self.reset_after_s)
        restart = ~np.isfinite(dt) | (dt > self.reset_after_s)
        i_f, d_f = index[fresh], dt[fresh][:, None]
        pred = self.pos_m[i_f] + self.vel_m_s[i_f] * d_f
        resid = z[fresh] - pred
        self.pos_m[i_f] = pred + self.alpha * resid
        self.vel_m_s[i_f] = self.vel_m_s[i_f] + (self.beta / d_f) * resid
        i_r = index[restart]
        self.pos_m[i_r] = z[restart]
        self.vel_m_s[i_r] = 0.0
        self.t_s[index[fresh | restart]] = t_s
        # dt < min_dt_s (a repeated, reordered or corrupted frame) is ignored.

    def age_s(self, now_s: float) -> np.ndarray:
        """(N,) time since each body's last measurement [s] (inf if never seen)."""
        age_s: np.ndarray = now_s - self.t_s
        return age_s


def finite_difference(pos_m: np.ndarray, t_s: np.ndarray) -> np.ndarray:
    """Velocity by backward differences of a (T, 3) track at times (T,), first row zero."""
    vel = np.zeros_like(pos_m, dtype=float)
    vel[1:] = np.diff(pos_m, axis=0) / np.diff(t_s)[:, None]
    return vel


@dataclass
class VelocityBias:
    """How far each vehicle's reported horizontal velocity is from the rate of its own reported
    position, low-passed: b = v_position_rate - v_reported [m/s], (N, 2), vectorized over vehicles.

    A GPS autopilot's estimator can report a velocity that its own position does not follow:
    PX4 SIH's EKF2 velocity was 0.2-0.6 m/s off its own LOCAL_POSITION_NED rate, and off the
    truth, sideways while flying a 1 m/s leg (its position 0.1-0.5 m off; docs/autopilots.md).
    DRCA's prediction needs the velocity the positions follow (reported + b); the autopilot
    flies a velocity setpoint in its own estimate's terms (setpoint - b).

    Each pair of consecutive samples gives one measurement: the position change over the
    autopilot's own sample times, minus the mean of the two reported velocities; it moves b by
    1 - exp(-dt/tau_s) of the difference. A pair that implies a jump (an estimator reset: more
    than ``max_step_m_s`` from the reported velocity) or comes after a gap longer than
    ``max_dt_s`` is skipped; |b| never exceeds ``limit_m_s``. What is applied
    (``applied_ne_m_s``) is b shrunk towards zero by ``deadband_m_s``: an estimate whose
    position follows its velocity (ArduCopter SITL, sitl-mock: |b| 0.02-0.06 m/s from noise and
    sampling) is flown as reported, and a real offset loses only that much of its correction.
    """

    n_vehicles: int
    tau_s: float = 1.0
    deadband_m_s: float = 0.1
    limit_m_s: float = 1.0
    max_step_m_s: float = 2.0
    max_dt_s: float = 0.5
    min_dt_s: float = 1e-3

    def __post_init__(self) -> None:
        if not (math.isfinite(self.tau_s) and self.tau_s > 0):
            raise ValueError(f"tau_s must be > 0, got {self.tau_s}")
        n = self.n_vehicles
        self.bias_ne_m_s = np.zeros((n, 2))
        """(N, 2) the learnt bias b [m/s]."""
        self.applied_ne_m_s = np.zeros((n, 2))
        """(N, 2) b less the deadband [m/s]: what the daemon adds to the reported velocity."""
        self._t_s = np.full(n, np.nan)
        self._pos_ne_m = np.full((n, 2), np.nan)
        self._vel_ne_m_s = np.full((n, 2), np.nan)

    def update(self, sample_t_s: np.ndarray, pos_ne_m: np.ndarray,
               vel_ne_m_s: np.ndarray) -> np.ndarray:
        """Fold in each vehicle's latest sample: (N,) its time [s; the autopilot's clock], (N, 2)
        position [m] and reported velocity [m/s], in one frame. A row whose time did not move
        is left as it was. Returns the (N, 2) bias to apply (``applied_ne_m_s``)."""
        t = np.asarray(sample_t_s, dtype=float)
        with np.errstate(all="ignore"):       # rows not used are never read
            dt = t - self._t_s
            new = ~(dt == 0.0) & np.isfinite(t) & np.isfinite(pos_ne_m).all(axis=1) \
                & np.isfinite(vel_ne_m_s).all(axis=1)
            if not new.any():
                return self.applied_ne_m_s
            rate = (pos_ne_m - self._pos_ne_m) / dt[:, None]
            innovation = rate - 0.5 * (vel_ne_m_s + self._vel_ne_m_s)
            use = new & (dt >= self.min_dt_s) & (dt <= self.max_dt_s) \
                & (np.hypot(innovation[:, 0], innovation[:, 1]) <= self.max_step_m_s)
        gain = np.where(use, -np.expm1(-np.where(use, dt, 0.0) / self.tau_s), 0.0)[:, None]
        bias = self.bias_ne_m_s + gain * (np.where(use[:, None], innovation, 0.0)
                                          - self.bias_ne_m_s)
        norm = np.maximum(np.hypot(bias[:, 0], bias[:, 1]), 1e-12)
        self.bias_ne_m_s = bias * np.minimum(1.0, self.limit_m_s / norm)[:, None]
        self.applied_ne_m_s = self.bias_ne_m_s * np.maximum(
            0.0, 1.0 - self.deadband_m_s / np.minimum(norm, self.limit_m_s))[:, None]
        self._t_s = np.where(new, t, self._t_s)
        self._pos_ne_m = np.where(new[:, None], pos_ne_m, self._pos_ne_m)
        self._vel_ne_m_s = np.where(new[:, None], vel_ne_m_s, self._vel_ne_m_s)
        return self.applied_ne_m_s
