"""Command paths: from the mission's desired velocity to the setpoint sent to each vehicle.

Two pure paths, both returning every intermediate so that each can be logged:

* ``additive_velocity``: the Boeing VSTL path (thesis chapter 4, figures 4.1-4.2; DESIGN.md
  section 4). u_d = (v_d - v)/dt, u = DRCA(u_d), v_cmd = v + u dt, dv_add = v_cmd - v_d, and the
  vehicle is sent v_d + dv_add (= v_cmd) as a velocity setpoint.
* ``acceleration``: what the thesis's conclusion asks for. u_d = (v_d - v)/accel_tau_s and u is
  sent as an acceleration setpoint, with no dt gain in the loop.

The vertical axis is not part of DRCA: the desired vertical velocity passes through unchanged.
Arrays: rows are vehicles; (N, 3) arrays are NED.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from gcs.core import drca
from gcs.core.params import DrcaParams, Geofence

PATHS = ("velocity", "acceleration")

#: An implementation of :func:`gcs.core.drca.step` (same arguments, same result): the numpy
#: reference or a compiled kernel (gcs.kernels.drca_step_for picks one from DrcaParams.kernel).
DrcaStep = Callable[..., drca.DrcaResult]
#: An implementation of :func:`run_path` (same arguments, same result): the reference or its
#: compiled twin (gcs.kernels.run_path_for picks one from DrcaParams.kernel).
RunPath = Callable[..., "CommandOutput"]


@dataclass(frozen=True, slots=True)
class CommandOutput:
    """Everything one tick of a command path computed, for N vehicles."""

    path: str
    """"velocity" (additive velocity) or "acceleration"."""
    vel_des_ned_m_s: np.ndarray
    """(N, 3) v_d after the geofence [m/s; NED]."""
    u_d_ne_m_s2: np.ndarray
    """(N, 2) desired control handed to DRCA [m/s^2; NE]."""
    drca: drca.DrcaResult
    """DRCA output and flags."""
    vel_cmd_ned_m_s: np.ndarray
    """(N, 3) v_cmd = v + u dt; NaN on the acceleration path [m/s; NED]."""
    dv_add_ned_m_s: np.ndarray
    """(N, 3) additive velocity v_cmd - v_d; NaN on the acceleration path [m/s; NED]."""
    setpoint_vel_ned_m_s: np.ndarray
    """(N, 3) velocity setpoint sent (NaN horizontally on the acceleration path) [m/s; NED]."""
    setpoint_acc_ned_m_s2: np.ndarray
    """(N, 3) acceleration setpoint sent; NaN on the velocity path [m/s^2; NED]."""


def _head(obj: object, n: int) -> dict[str, Any]:
    return {f.name: getattr(obj, f.name)[:n] for f in dataclasses.fields(obj)     # type: ignore
            if isinstance(getattr(obj, f.name), np.ndarray)}


def head_rows(out: CommandOutput, n: int) -> CommandOutput:
    """``out`` with only its first ``n`` rows: the controller's own vehicles, when the rows
    after them were obstacles (other shards' vehicles, gcs.core.remote_fleet)."""
    return dataclasses.replace(out, drca=dataclasses.replace(out.drca, **_head(out.drca, n)),
                               **_head(out, n))


def apply_geofence(pos_ned_m: np.ndarray, vel_des_ned_m_s: np.ndarray,
                   fence: Geofence | None) -> np.ndarray:
    """Zero each desired-velocity component that points out of the fence near its side.

    pos_ned_m, vel_des_ned_m_s: (N, 3). Returns a new (N, 3) array (thesis chapter 4).
    """
    v_d = np.array(vel_des_ned_m_s, dtype=float)
    if fence is None:
        return v_d
    north, east = pos_ned_m[:, 0], pos_ned_m[:, 1]
    m = fence.margin_m
    v_d[:, 0] = np.where((north > fence.north_max_m - m) & (v_d[:, 0] > 0), 0.0, v_d[:, 0])
    v_d[:, 0] = np.where((north < fence.north_min_m + m) & (v_d[:, 0] < 0), 0.0, v_d[:, 0])
    v_d[:, 1] = np.where((east > fence.east_max_m - m) & (v_d[:, 1] > 0), 0.0, v_d[:, 1])
    v_d[:, 1] = np.where((east < fence.east_min_m + m) & (v_d[:, 1] < 0), 0.0, v_d[:, 1])
    return v_d


def velocity_gain_s(params: DrcaParams) -> float:
    """Gain between acceleration and velocity setpoint on the velocity path [s].

    all_turn_left: the thesis's dt. barrier: the vehicle's velocity-loop time constant, so that
    the setpoint v + u tau makes the vehicle accelerate by the filtered u (docs/drca.md).
    """
    return params.vel_tau_s if params.maneuver == "barrier" else params.dt_gain_s


def run_path(path: str, pos_ned_m: np.ndarray, vel_ned_m_s: np.ndarray,
             vel_des_ned_m_s: np.ndarray, params: DrcaParams, *,
             active: np.ndarray | None = None, present: np.ndarray | None = None,
             d_sep_m: np.ndarray | None = None, priority: np.ndarray | None = None,
             drca_step: DrcaStep = drca.step) -> CommandOutput:
    """One tick of the named command path ("velocity" or "acceleration") for all vehicles.

    pos_ned_m, vel_ned_m_s, vel_des_ned_m_s: (N, 3). active, present, d_sep_m, priority (the
    barrier's only): see drca.step.
    drca_step: the DRCA implementation to run (default the numpy reference).
    """
    if path not in PATHS:
        raise ValueError(f"command path must be one of {PATHS}, got {path!r}")
    v_d = apply_geofence(pos_ned_m, vel_des_ned_m_s, params.geofence)
    vel_ne = vel_ned_m_s[:, :2]
    gain_s = velocity_gain_s(params) if path == "velocity" else params.accel_tau_s
    u_d = (v_d[:, :2] - vel_ne) / gain_s
    # the barrier maneuver also needs v_d and the gain (gcs.kernels runs it on numpy)
    extra = {} if params.maneuver == "all_turn_left" else {
        "vel_des_ne_m_s": v_d[:, :2], "gain_s": gain_s, "priority": priority}
    result = drca_step(pos_ned_m[:, :2], vel_ne, u_d, params,
                       active=active, present=present, d_sep_m=d_sep_m, **extra)
    nan3 = np.full_like(v_d, np.nan)
    if path == "velocity":
        vel_cmd = v_d.copy()
        vel_cmd[:, :2] = vel_ne + result.u_ne_m_s2 * gain_s
        dv_add = vel_cmd - v_d
        return CommandOutput(path, v_d, u_d, result, vel_cmd, dv_add,
                             setpoint_vel_ned_m_s=v_d + dv_add, setpoint_acc_ned_m_s2=nan3)
    sp_vel = nan3.copy()
    sp_vel[:, 2] = v_d[:, 2]
    sp_acc = np.zeros_like(v_d)
    sp_acc[:, :2] = result.u_ne_m_s2
    sp_acc[:, 2] = np.nan
    return CommandOutput(path, v_d, u_d, result, nan3, nan3.copy(),
                         setpoint_vel_ned_m_s=sp_vel, setpoint_acc_ned_m_s2=sp_acc)


#: A horizontal velocity setpoint above this many times the path's largest (s_max plus u_max
#: times its velocity gain: up to 6.9 m/s for the barrier on a 1 s velocity loop) is refused as
#: absurd.
SETPOINT_SPEED_FACTOR = 2.0
#: A vertical velocity setpoint above this is refused as absurd [m/s].
SETPOINT_MAX_VERTICAL_M_S = 3.0
#: An acceleration setpoint above this many times u_max is refused as absurd.
SETPOINT_ACCEL_FACTOR = 2.0


def setpoints_sane(out: CommandOutput, params: DrcaParams) -> np.ndarray:
    """(N,) bool: each vehicle's setpoint is finite where it is used and within sane bounds.

    The last gate before the radio: whatever went wrong upstream, a vehicle is never sent a
    non-finite or absurd setpoint (the daemon sends a zero-velocity hold instead and counts it).
    """
    vel = out.setpoint_vel_ned_m_s
    if out.path == "velocity":
        h = vel
        limit = SETPOINT_SPEED_FACTOR * (params.s_max_m_s
                                         + params.u_max_m_s2 * velocity_gain_s(params))
    else:
        h = out.setpoint_acc_ned_m_s2
        limit = SETPOINT_ACCEL_FACTOR * params.u_max_m_s2
    # a NaN fails every comparison and hypot of an infinity is infinite, so a non-finite
    # component fails its bound; hypot of two finite values near 1e308 overflows to inf
    with np.errstate(over="ignore"):
        return np.asarray((np.abs(vel[:, 2]) <= SETPOINT_MAX_VERTICAL_M_S)
                          & (np.hypot(h[:, 0], h[:, 1]) <= limit))
