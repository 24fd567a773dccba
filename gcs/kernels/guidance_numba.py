"""The mission executor's guidance law compiled with numba: ``gcs.mission.executor.guidance_law``
in one loop over the vehicles.

The numpy function is the reference (tests/property/test_guidance_kernel.py: the same v_d and
carrot, to the bit, on random executor states); at 100 vehicles in the daemon's tick its
30-odd numpy calls were 0.08-0.10 ms (docs/daemon.md). Each row depends on its own row only,
so the loop does per row what the reference does per column, with the same float operations in
the same order (numpy's hypot, sign, minimum and clip are libm's hypot, a sign, and NaN-keeping
comparisons here). The fleet controller hands it to every run's executor where the DRCA kernel
is numba (``drca.kernel``); compiled code is cached in ``$NUMBA_CACHE_DIR``
(gcs/kernels/__init__.py).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from gcs.mission import executor

_TAKEOFF, _GOTO, _LAND = executor._TAKEOFF, executor._GOTO, executor._LAND


@numba.njit(cache=True)
def _nan_min(a: float, b: float) -> float:
    """np.minimum: a NaN wins."""
    return a if (a != a or a < b) else b


@numba.njit(cache=True)
def _law(t_s, law, air, speed, t_start_s, start, direction, length_m, carrot_state, target_d_m,
         pos, k_p, s_max, climb, vel, carrot):
    for i in range(law.shape[0]):
        elapsed_s = t_s - t_start_s[i]
        goto = air[i] and law[i] == _GOTO
        travelled_m = _nan_min(speed[i] * elapsed_s, length_m[i])
        moving = goto and travelled_m < length_m[i]
        v_carrot = np.zeros(3)
        for k in range(3):
            carrot[i, k] = (start[i, k] + direction[i, k] * travelled_m if goto
                            else carrot_state[i, k])
            if moving:
                v_carrot[k] = direction[i, k] * speed[i]
        if air[i] and law[i] == _LAND:
            carrot[i, 2] = _nan_min(start[i, 2] + speed[i] * elapsed_s, 0.0)
        if not air[i]:
            vel[i, :] = 0.0
            continue
        vel[i, 0] = v_carrot[0] + k_p * (carrot[i, 0] - pos[i, 0])
        vel[i, 1] = v_carrot[1] + k_p * (carrot[i, 1] - pos[i, 1])
        speed_h = math.hypot(vel[i, 0], vel[i, 1])
        scale = s_max / speed_h if speed_h > s_max else 1.0
        vel[i, 0] *= scale
        vel[i, 1] *= scale
        if law[i] == _LAND:
            vel[i, 2] = speed[i]
        elif law[i] == _TAKEOFF:
            dz = target_d_m[i] - pos[i, 2]
            sign = 1.0 if dz > 0 else -1.0 if dz < 0 else dz    # np.sign: 0 and NaN stay
            vel[i, 2] = sign * speed[i]
        else:
            hold_d = k_p * (carrot[i, 2] - pos[i, 2])
            hold_d = min(max(hold_d, -climb), climb) if hold_d == hold_d else hold_d
            vel[i, 2] = v_carrot[2] + hold_d


def guidance_law(t_s: float, law: np.ndarray, air: np.ndarray, speed: np.ndarray,
                 t_start_s: np.ndarray, start: np.ndarray, direction: np.ndarray,
                 length_m: np.ndarray, carrot_state: np.ndarray, target_d_m: np.ndarray,
                 pos: np.ndarray, k_p_1_s: float, s_max_m_s: float, climb_speed_m_s: float
                 ) -> tuple[np.ndarray, np.ndarray]:
    """:func:`gcs.mission.executor.guidance_law`, compiled (same arguments, same results)."""
    n = len(law)
    vel, carrot = np.empty((n, 3)), np.empty((n, 3))
    f64, c = np.float64, np.ascontiguousarray     # one signature, the warm-up's: no compile later
    _law(float(t_s), c(law, np.int64), c(air, np.bool_), c(speed, f64), c(t_start_s, f64),
         c(start, f64), c(direction, f64), c(length_m, f64), c(carrot_state, f64),
         c(target_d_m, f64), c(pos, f64), float(k_p_1_s), float(s_max_m_s),
         float(climb_speed_m_s), vel, carrot)
    return vel, carrot


def warm_up() -> None:
    """Compile (or load from the cache) before the first tick."""
    one, three = np.zeros(1), np.zeros((1, 3))
    guidance_law(0.0, np.zeros(1, np.int64), np.ones(1, bool), one, one, three, three, one,
                 three, one, three, 1.0, 1.0, 0.5)
