"""The vehicles' frames and the fleet frame, compiled: gcs.io.geo.to_fleet and into_vehicles.

The numpy functions are the reference (tests/property/test_frames_kernel.py: the same arrays to
1e-9 on hostile values). They are a few ``einsum`` calls with their temporaries; at 100
vehicles in the daemon's tick, which starts on a core that has just woken, the two took about
80 us of it, and one loop over the vehicles takes a few. The daemon uses these where its DRCA
kernel is numba (``drca.kernel``); compiled code is cached in ``$NUMBA_CACHE_DIR``
(gcs/kernels/__init__.py).
"""

from __future__ import annotations

import numba
import numpy as np


@numba.njit(cache=True)
def _to_fleet(off, rot, ground_d, pos, vel, out_pos, out_vel):
    for i in range(pos.shape[0]):
        x, y = pos[i, 0], pos[i, 1]
        out_pos[i, 0] = off[i, 0] + (rot[i, 0, 0] * x + rot[i, 0, 1] * y)
        out_pos[i, 1] = off[i, 1] + (rot[i, 1, 0] * x + rot[i, 1, 1] * y)
        out_pos[i, 2] = pos[i, 2] - ground_d[i]
        x, y = vel[i, 0], vel[i, 1]
        out_vel[i, 0] = rot[i, 0, 0] * x + rot[i, 0, 1] * y
        out_vel[i, 1] = rot[i, 1, 0] * x + rot[i, 1, 1] * y
        out_vel[i, 2] = vel[i, 2]


@numba.njit(cache=True)
def _into_vehicles(rot, vec, out):
    for i in range(vec.shape[0]):
        x, y = vec[i, 0], vec[i, 1]
        out[i, 0] = rot[i, 0, 0] * x + rot[i, 1, 0] * y
        out[i, 1] = rot[i, 0, 1] * x + rot[i, 1, 1] * y
        out[i, 2] = vec[i, 2]


def to_fleet(frames_off: np.ndarray, frames_rot: np.ndarray, ground_down_m: np.ndarray,
             pos_ned_m: np.ndarray, vel_ned_m_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:func:`gcs.io.geo.to_fleet`, compiled: the same arguments, new arrays returned."""
    f64, c = np.float64, np.ascontiguousarray   # one signature, the warm-up's
    pos, vel = np.empty(np.shape(pos_ned_m)), np.empty(np.shape(vel_ned_m_s))
    _to_fleet(c(frames_off, f64), c(frames_rot, f64), c(ground_down_m, f64), c(pos_ned_m, f64),
              c(vel_ned_m_s, f64), pos, vel)
    return pos, vel


def into_vehicles(frames_rot: np.ndarray, fleet_ned: np.ndarray) -> np.ndarray:
    """:func:`gcs.io.geo.into_vehicles`, compiled: the same arguments, a new array returned."""
    own = np.empty(np.shape(fleet_ned))
    _into_vehicles(np.ascontiguousarray(frames_rot, np.float64),
                   np.ascontiguousarray(fleet_ned, np.float64), own)
    return own


def warm_up() -> None:
    """Compile (or load from the cache) before the first tick."""
    rot, one = np.eye(2)[None], np.zeros((1, 3))
    to_fleet(np.zeros((1, 2)), rot, np.zeros(1), one, one)
    into_vehicles(rot, one)
