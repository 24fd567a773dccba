"""The velocity command path around the compiled barrier, in one compiled call.

:func:`run_path` is :func:`gcs.core.command.run_path` with the same arguments and the same
:class:`~gcs.core.command.CommandOutput`: for ``path = "velocity"`` with
``drca_step = barrier_numba.step`` (the daemon's default DRCA on ``kernel = "numba"``) it runs the
geofence, u_d, the barrier kernel and the additive velocity (v_cmd, dv_add, the setpoint) in one
compiled function; any other combination, and any input the reference would refuse, goes to the
reference (which raises its own error). The same float operations in the same order as the
reference, per element instead of per array: tests/property/test_command_kernel.py holds every
output to the reference's bits.

Why: at 100 vehicles the path's numpy glue (about 20 array operations around the kernel, each
a few microseconds in a tick that starts on cold caches) cost the daemon's tick more than the
barrier kernel's own pairs.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from gcs.core import command, drca
from gcs.core.command import CommandOutput
from gcs.core.params import DrcaParams, Geofence
from gcs.kernels import LastParams, barrier_numba


@LastParams
def _fence(params: DrcaParams) -> np.ndarray:
    """(has, north_min, north_max, east_min, east_max, margin) of the geofence."""
    f = params.geofence
    if f is None:
        return np.zeros(6)
    return np.array([1.0, f.north_min_m, f.north_max_m, f.east_min_m, f.east_max_m, f.margin_m])


@numba.njit(cache=True)
def _path(pos3, vel3, vd3, fence, gain, active, present, d_veh, priority, oct_nrm, sc, body,
          dense_max):
    n = pos3.shape[0]
    v_d = vd3.copy()
    if fence[0] > 0.0:                      # command.apply_geofence, component by component
        n_min, n_max, e_min, e_max, m = fence[1], fence[2], fence[3], fence[4], fence[5]
        for i in range(n):
            if pos3[i, 0] > n_max - m and v_d[i, 0] > 0:
                v_d[i, 0] = 0.0
            if pos3[i, 0] < n_min + m and v_d[i, 0] < 0:
                v_d[i, 0] = 0.0
            if pos3[i, 1] > e_max - m and v_d[i, 1] > 0:
                v_d[i, 1] = 0.0
            if pos3[i, 1] < e_min + m and v_d[i, 1] < 0:
                v_d[i, 1] = 0.0
    pos, vel = np.empty((n, 2)), np.empty((n, 2))
    u_d, intent = np.empty((n, 2)), np.empty((n, 2))
    finite = True
    for i in range(n):
        for k in range(2):
            pos[i, k], vel[i, k], intent[i, k] = pos3[i, k], vel3[i, k], v_d[i, k]
            u_d[i, k] = (v_d[i, k] - vel3[i, k]) / gain
            finite = finite and math.isfinite(pos[i, k]) and math.isfinite(vel[i, k]) \
                and math.isfinite(u_d[i, k])
    if not finite:          # the caller has the reference raise drca.step's error; the
        pos[:], vel[:], u_d[:], intent[:] = 0.0, 0.0, 0.0, 0.0     # kernel runs on zeros
    out = barrier_numba._kernel(pos, vel, u_d, intent, active, present, d_veh, priority,
                                oct_nrm, sc, body, dense_max)
    u = out[0]
    vel_cmd = v_d.copy()
    for i in range(n):
        for k in range(2):
            vel_cmd[i, k] = vel[i, k] + u[i, k] * gain
    dv_add = vel_cmd - v_d
    return finite, v_d, u_d, out, (vel_cmd, dv_add, v_d + dv_add, np.full((n, 3), np.nan))


def run_path(path: str, pos_ned_m: np.ndarray, vel_ned_m_s: np.ndarray,
             vel_des_ned_m_s: np.ndarray, params: DrcaParams, *,
             active: np.ndarray | None = None, present: np.ndarray | None = None,
             d_sep_m: np.ndarray | None = None, priority: np.ndarray | None = None,
             drca_step: command.DrcaStep = drca.step) -> CommandOutput:
    """:func:`gcs.core.command.run_path`: compiled for the velocity path on the barrier kernel,
    the reference otherwise (see the module docstring)."""
    pos = np.ascontiguousarray(pos_ned_m, dtype=np.float64)
    vel = np.ascontiguousarray(vel_ned_m_s, dtype=np.float64)
    v_des = np.ascontiguousarray(vel_des_ned_m_s, dtype=np.float64)
    n = pos.shape[0] if pos.ndim == 2 else -1
    if path == "velocity" and drca_step is barrier_numba.step \
            and params.maneuver == "barrier" and not barrier_numba.unsupported(params) \
            and pos.shape == (n, 3) and vel.shape == pos.shape and v_des.shape == pos.shape:
        gain_s = command.velocity_gain_s(params)
        ok, v_d, u_d, out, cmd = _path(
            pos, vel, v_des, _fence(params), gain_s,
            *barrier_numba.kernel_args(params, n, active, present, d_sep_m, priority, gain_s))
        if ok:
            vel_cmd, dv_add, setpoint, nan3 = cmd
            return CommandOutput(path, v_d, u_d, barrier_numba.result(out, params), vel_cmd,
                                 dv_add, setpoint_vel_ned_m_s=setpoint,
                                 setpoint_acc_ned_m_s2=nan3)
    return command.run_path(path, pos_ned_m, vel_ned_m_s, vel_des_ned_m_s, params,
                            active=active, present=present, d_sep_m=d_sep_m, priority=priority,
                            drca_step=drca_step)


def warm_up() -> None:
    """Compile (or load from the cache) the fused path now, on the signature the tick calls."""
    params = DrcaParams(maneuver="barrier", barrier_approach_s=1.0,
                        geofence=Geofence(-50.0, 50.0, -50.0, 50.0, 1.0))
    pos = np.array([[0.0, 0.0, -1.0], [1.6, 0.1, -1.0], [50.0, 0.0, -1.0]])
    vel = np.array([[1.0, 0.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
    run_path("velocity", pos, vel, vel, params, d_sep_m=np.full(3, 1.5),
             drca_step=barrier_numba.step)
