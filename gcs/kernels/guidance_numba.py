"""The mission executor's per-tick array functions compiled with numba: its guidance law
(``gcs.mission.executor.guidance_law``) and command-completion test (``command_done``), each in
one loop over the vehicles.

The numpy functions are the references (tests/property/test_guidance_kernel.py: the same v_d
and carrot, to the bit, and the same done and late, on random executor states); at 100
vehicles in the daemon's tick the guidance law's 30-odd numpy calls were 0.08-0.10 ms, and the
completion test's 15 a third of the sequencing's 0.085 ms (docs/daemon.md). Each row depends
on its own row only, so a loop does per row what the reference does per column, with the same
float operations in the same order (numpy's hypot, sign, minimum and clip are libm's hypot, a
sign, and NaN-keeping comparisons here; a row's norm is the same three squares summed left to
right). The fleet controller hands :data:`KERNELS` to every run's executor where the DRCA
kernel is numba (``drca.kernel``); compiled code is cached in ``$NUMBA_CACHE_DIR``
(gcs/kernels/__init__.py).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from gcs.mission import executor

_TAKEOFF, _GOTO, _ARRIVE, _HOLD, _LAND = (executor._TAKEOFF, executor._GOTO, executor._ARRIVE,
                                          executor._HOLD, executor._LAND)


@numba.njit(cache=True)
def _nan_min(a: float, b: float) -> float:
    """np.minimum: a NaN wins."""
    return a if (a != a or a < b) else b


@numba.njit(cache=True)
def _law(t_s, law, air, speed, t_start_s, start, direction, length_m, carrot_state, target_d_m,
         pos, k_p, s_max, climb, vel, carrot):
    for i in range(law.shape[0]):       # scalars, no per-row array: an allocation or a view
        elapsed_s = t_s - t_start_s[i]  # per vehicle cost more than its arithmetic
        goto = air[i] and law[i] == _GOTO
        travelled_m = _nan_min(speed[i] * elapsed_s, length_m[i])
        moving = goto and travelled_m < length_m[i]
        for k in range(3):
            carrot[i, k] = (start[i, k] + direction[i, k] * travelled_m if goto
                            else carrot_state[i, k])
        v_carrot_n = direction[i, 0] * speed[i] if moving else 0.0
        v_carrot_e = direction[i, 1] * speed[i] if moving else 0.0
        v_carrot_d = direction[i, 2] * speed[i] if moving else 0.0
        if air[i] and law[i] == _LAND:
            carrot[i, 2] = _nan_min(start[i, 2] + speed[i] * elapsed_s, 0.0)
        if not air[i]:
            vel[i, 0] = vel[i, 1] = vel[i, 2] = 0.0
            continue
        vel[i, 0] = v_carrot_n + k_p * (carrot[i, 0] - pos[i, 0])
        vel[i, 1] = v_carrot_e + k_p * (carrot[i, 1] - pos[i, 1])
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
            vel[i, 2] = v_carrot_d + hold_d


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


@numba.njit(cache=True)
def _done(t_s, law, pos, ground, t_start_s, speed, length_m, carrot, radius_m, target_d_m,
          duration_s, timeout_s, tol_m, eps_s, done, late):
    for i in range(law.shape[0]):
        elapsed_s = t_s - t_start_s[i]
        d0, d1, d2 = pos[i, 0] - carrot[i, 0], pos[i, 1] - carrot[i, 1], pos[i, 2] - carrot[i, 2]
        arrived = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2) <= radius_m[i]
        code = law[i]
        if code == _TAKEOFF:
            done[i] = not ground[i] and abs(pos[i, 2] - target_d_m[i]) <= tol_m
        elif code == _GOTO:
            done[i] = speed[i] * elapsed_s >= length_m[i] - speed[i] * eps_s
        elif code == _ARRIVE:
            done[i] = arrived
        elif code == _HOLD:
            done[i] = elapsed_s >= duration_s[i] - eps_s
        elif code == _LAND:
            done[i] = ground[i]
        else:
            done[i] = False
        late[i] = code == _ARRIVE and not arrived and elapsed_s > timeout_s[i] + eps_s


def command_done(t_s: float, law: np.ndarray, pos: np.ndarray, ground: np.ndarray,
                 t_start_s: np.ndarray, speed: np.ndarray, length_m: np.ndarray,
                 carrot: np.ndarray, radius_m: np.ndarray, target_d_m: np.ndarray,
                 duration_s: np.ndarray, timeout_s: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray]:
    """:func:`gcs.mission.executor.command_done`, compiled (same arguments, same results)."""
    n = len(law)
    done, late = np.empty(n, np.bool_), np.empty(n, np.bool_)
    f64, c = np.float64, np.ascontiguousarray
    _done(float(t_s), c(law, np.int64), c(pos, f64), c(ground, np.bool_), c(t_start_s, f64),
          c(speed, f64), c(length_m, f64), c(carrot, f64), c(radius_m, f64),
          c(target_d_m, f64), c(duration_s, f64), c(timeout_s, f64),
          executor.TAKEOFF_ALT_TOL_M, executor._TIME_EPS_S, done, late)
    return done, late


KERNELS = executor.ExecutorKernels(guidance_law, command_done)


def warm_up() -> None:
    """Compile (or load from the cache) before the first tick."""
    one, three = np.zeros(1), np.zeros((1, 3))
    guidance_law(0.0, np.zeros(1, np.int64), np.ones(1, bool), one, one, three, three, one,
                 three, one, three, 1.0, 1.0, 0.5)
    command_done(0.0, np.zeros(1, np.int64), three, np.ones(1, bool), one, one, one, three,
                 one, one, one, one)
