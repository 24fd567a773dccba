"""State fusion compiled with numba: ``gcs.core.fleet_state.StateFusion.fuse`` in one pass.

The numpy class is the reference: :class:`CompiledStateFusion` is that class with
:meth:`~CompiledStateFusion.fuse` replaced, the same state arrays updated and the same
:class:`~gcs.core.fleet_state.FleetSnapshot` returned (tests/property/test_fusion_kernel.py
flies sequences of hostile samples through both and compares every output and every state
array exactly). The reference is about 80 numpy calls on (N,) and (N, 3) arrays; at 100
vehicles in the daemon's tick that was 0.20 ms of it (docs/daemon.md), here it is one loop
over the vehicles. Each row depends on its own row only, so the loop does per row what the
reference does per column, in its order: the plausibility gate of both samples
(gcs.core.plausibility, norms summed in the reference's order), the telemetry agreement, the
choice of source, the last fresh state, and the separation grown for an unseen vehicle.

The daemon uses it where its DRCA kernel is numba (``drca.kernel``); compiled code is cached in
``$NUMBA_CACHE_DIR`` (gcs/kernels/__init__.py).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from gcs.core.fleet_state import SOURCES, TELEMETRY_AGREE_M, FleetSnapshot, StateFusion
from gcs.kernels.gate_numba import jump_ok, position_ok


@numba.njit(cache=True)
def _gate(p: np.ndarray, v: np.ndarray, last: np.ndarray, i: int, dt_s: float,
          limits: np.ndarray) -> bool:
    """Plausibility.sample_ok & jump_ok for row i's sample."""
    p0, p1, p2 = p[i, 0], p[i, 1], p[i, 2]
    v0, v1, v2 = v[i, 0], v[i, 1], v[i, 2]
    speed_ok = False
    if math.isfinite(v0) and math.isfinite(v1) and math.isfinite(v2):
        speed_ok = math.sqrt(v0 * v0 + v1 * v1 + v2 * v2) <= limits[3]
    return (position_ok(p0, p1, p2, limits) and speed_ok
            and jump_ok(p0, p1, p2, last[i, 0], last[i, 1], last[i, 2], dt_s, limits))


@numba.njit(cache=True)
def _fuse(now_s, m_pos, m_vel, m_age, m_timeout, t_pos, t_vel, t_age, t_timeout, link_up,
          limits, d_sep_m, tel_err_m, cap_m, last_pos, last_speed, last_fresh_t, rej_mocap,
          rej_tel, tel_ok_out, tel_refused, tel_agrees, pos, vel, age, fresh, d_sep, code):
    for i in range(m_pos.shape[0]):
        dt_s = now_s - last_fresh_t[i]
        mocap_fresh = m_age[i] <= m_timeout
        mocap_ok = _gate(m_pos, m_vel, last_pos, i, dt_s, limits)
        use_mocap = mocap_fresh and mocap_ok
        tel_current = t_age[i] <= t_timeout and link_up[i]
        tel_ok = _gate(t_pos, t_vel, last_pos, i, dt_s, limits)
        if use_mocap and tel_current and tel_ok:
            e0, e1 = t_pos[i, 0] - m_pos[i, 0], t_pos[i, 1] - m_pos[i, 1]
            tel_agrees[i] = math.sqrt(e0 * e0 + e1 * e1) <= TELEMETRY_AGREE_M + tel_err_m
        tel_fresh = not use_mocap and tel_current and tel_agrees[i]
        tel_ok_out[i] = tel_ok
        tel_refused[i] = tel_current and not tel_ok
        use_tel = tel_fresh and tel_ok
        rej_mocap[i] += mocap_fresh and not mocap_ok
        rej_tel[i] += tel_fresh and not tel_ok
        is_fresh = use_mocap or use_tel
        fresh[i] = is_fresh
        if is_fresh:
            for j in range(3):
                p_j = m_pos[i, j] if use_mocap else t_pos[i, j]
                last_pos[i, j] = p_j
                pos[i, j] = p_j
                vel[i, j] = m_vel[i, j] if use_mocap else t_vel[i, j]
            last_speed[i] = math.sqrt(vel[i, 0] * vel[i, 0] + vel[i, 1] * vel[i, 1])
            last_fresh_t[i] = now_s
            age[i] = m_age[i] if use_mocap else t_age[i]
        known = (math.isfinite(last_pos[i, 0]) and math.isfinite(last_pos[i, 1])
                 and math.isfinite(last_pos[i, 2]))
        stale = not is_fresh and known
        unseen_s = now_s - last_fresh_t[i] if known else 0.0
        if not is_fresh:
            for j in range(3):
                pos[i, j] = last_pos[i, j]
                vel[i, j] = 0.0
            age[i] = unseen_s if known else np.inf
        growth = 0.0
        if stale:
            travel_m = last_speed[i] * unseen_s
            growth = 2.0 * (cap_m if travel_m > cap_m else travel_m)   # np.minimum: NaN stays
        growth += 2.0 * tel_err_m if use_tel else 0.0
        d_sep[i] = d_sep_m + growth
        code[i] = 0 if use_mocap else 1 if use_tel else 2 if stale else 3


class CompiledStateFusion(StateFusion):
    """:class:`~gcs.core.fleet_state.StateFusion` with :meth:`fuse` compiled (same state)."""

    def __init__(self, *args: object, **kwargs: object) -> None:
        super().__init__(*args, **kwargs)   # type: ignore[arg-type]
        self._limits = self.plausibility.limits()
        self._codes = np.full(len(self.last_pos), -1, np.int64)
        self._source: tuple[str, ...] = ()

    def fuse(self, now_s: float, *, mocap_pos: np.ndarray, mocap_vel: np.ndarray,
             mocap_age_s: np.ndarray, mocap_timeout_s: float, tel_pos: np.ndarray,
             tel_vel: np.ndarray, tel_age_s: np.ndarray, tel_timeout_s: float,
             link_up: np.ndarray) -> FleetSnapshot:
        n = len(self.last_pos)
        pos, vel = np.empty((n, 3)), np.empty((n, 3))
        age, d_sep = np.empty(n), np.empty(n)
        fresh, code = np.empty(n, bool), np.empty(n, np.int64)
        f64, c = np.float64, np.ascontiguousarray   # one signature, the warm-up's
        _fuse(float(now_s), c(mocap_pos, f64), c(mocap_vel, f64), c(mocap_age_s, f64),
              float(mocap_timeout_s), c(tel_pos, f64), c(tel_vel, f64), c(tel_age_s, f64),
              float(tel_timeout_s), c(link_up, np.bool_), self._limits, float(self.d_sep_m),
              float(self.telemetry_error_m), float(self.cap_m), self.last_pos,
              self.last_speed, self.last_fresh_t, self.rejected_mocap,
              self.rejected_telemetry, self.telemetry_ok, self.telemetry_refused,
              self.telemetry_agrees, pos, vel, age, fresh, d_sep, code)
        if not np.array_equal(code, self._codes):     # the names only when a source changes
            self._codes, self._source = code, tuple(SOURCES[k] for k in code.tolist())
        return FleetSnapshot(pos, vel, self._source, age, fresh, d_sep)


def warm_up() -> None:
    """Compile (or load from the cache) before the first tick."""
    fusion = CompiledStateFusion(1, 1.0)
    one = np.zeros((1, 3))
    fusion.fuse(0.0, mocap_pos=one, mocap_vel=one, mocap_age_s=np.zeros(1), mocap_timeout_s=0.1,
                tel_pos=one, tel_vel=one, tel_age_s=np.zeros(1), tel_timeout_s=0.5,
                link_up=np.ones(1, bool))
