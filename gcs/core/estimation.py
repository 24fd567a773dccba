"""Velocity from mocap positions: an alpha-beta filter per rigid body, vectorized over bodies.

Each update uses the real frame-to-frame dt of that body (frames can be dropped, so dt varies).
Gains follow the critically damped choice beta = alpha^2 / (2 - alpha). With alpha = 0.3 at 100 Hz
the velocity noise is a small fraction of a finite difference's (tests/unit/test_estimation.py
measures it) at the cost of a lag of a few frames. A body unseen for longer than ``reset_after_s``
starts again from its next position with zero velocity. Pure numpy; time enters as arguments.
Arrays: rows are bodies, (N, 3) NED.
"""

from __future__ import annotations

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
