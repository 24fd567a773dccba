"""The velocity bias compiled with numba: ``gcs.core.estimation.VelocityBias.update`` in one pass.

The numpy class is the reference: :class:`CompiledVelocityBias` is that class with
:meth:`~CompiledVelocityBias.update` replaced, the same state arrays updated and the same bias
returned (tests/property/test_bias_kernel.py flies sequences of hostile samples through both).
The reference is about 30 numpy calls on (N,) and (N, 2) arrays, 36 us at 100 vehicles hot and
more in the daemon's tick, which starts on a core that has just woken; here it is one loop over
the vehicles, each row doing what the reference does per column, in its order. The daemon uses
it where its DRCA kernel is numba (``drca.kernel``); compiled code is cached in
``$NUMBA_CACHE_DIR`` (gcs/kernels/__init__.py).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from gcs.core.estimation import VelocityBias


@numba.njit(cache=True)
def _update(t, pos, vel, sc, last_t, last_pos, last_vel, bias, applied):
    tau_s, deadband, limit, max_step, max_dt, min_dt = sc[0], sc[1], sc[2], sc[3], sc[4], sc[5]
    for i in range(t.shape[0]):
        dt = t[i] - last_t[i]
        p0, p1, v0, v1 = pos[i, 0], pos[i, 1], vel[i, 0], vel[i, 1]
        new = not (dt == 0.0) and math.isfinite(t[i]) and math.isfinite(p0) \
            and math.isfinite(p1) and math.isfinite(v0) and math.isfinite(v1)
        if not new:
            continue
        b0, b1 = bias[i, 0], bias[i, 1]
        in0 = (p0 - last_pos[i, 0]) / dt - 0.5 * (v0 + last_vel[i, 0])
        in1 = (p1 - last_pos[i, 1]) / dt - 0.5 * (v1 + last_vel[i, 1])
        if dt >= min_dt and dt <= max_dt and math.hypot(in0, in1) <= max_step:
            gain = -math.expm1(-dt / tau_s)
            b0, b1 = b0 + gain * (in0 - b0), b1 + gain * (in1 - b1)
        norm = max(math.hypot(b0, b1), 1e-12)
        clip = min(1.0, limit / norm)
        b0, b1 = b0 * clip, b1 * clip
        shrink = max(0.0, 1.0 - deadband / min(norm, limit))
        bias[i, 0], bias[i, 1] = b0, b1
        applied[i, 0], applied[i, 1] = b0 * shrink, b1 * shrink
        last_t[i] = t[i]
        last_pos[i, 0], last_pos[i, 1] = p0, p1
        last_vel[i, 0], last_vel[i, 1] = v0, v1


class CompiledVelocityBias(VelocityBias):
    """:class:`~gcs.core.estimation.VelocityBias` with :meth:`update` compiled (same state)."""

    def __post_init__(self) -> None:
        super().__post_init__()
        self._scalars = np.array([self.tau_s, self.deadband_m_s, self.limit_m_s,
                                  self.max_step_m_s, self.max_dt_s, self.min_dt_s])

    def update(self, sample_t_s: np.ndarray, pos_ne_m: np.ndarray,
               vel_ne_m_s: np.ndarray) -> np.ndarray:
        f64, c = np.float64, np.ascontiguousarray   # one signature, the warm-up's
        _update(c(sample_t_s, f64), c(pos_ne_m, f64), c(vel_ne_m_s, f64), self._scalars,
                self._t_s, self._pos_ne_m, self._vel_ne_m_s, self.bias_ne_m_s,
                self.applied_ne_m_s)
        return self.applied_ne_m_s


def warm_up() -> None:
    """Compile (or load from the cache) before the first tick."""
    CompiledVelocityBias(1).update(np.zeros(1), np.zeros((1, 2)), np.zeros((1, 2)))
