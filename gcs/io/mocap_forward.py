"""Mocap forwarded to the vehicles (``[mocap] forward``), each in its own local frame.

A vehicle without GPS (ArduPilot EK3_SRC1_* = 6 ExternalNav, PX4 EKF2_EV_CTRL) estimates its
position from what it is sent: VISION_POSITION_ESTIMATE (NED position, roll/pitch/yaw) or
ODOMETRY (NED position, quaternion, frame LOCAL_FRD, child BODY_FRD). Such a vehicle has no EKF
origin until it is given one: SET_GPS_GLOBAL_ORIGIN (the fleet origin's latitude and longitude,
altitude 0, which PX4 needs) is sent until its GPS_GLOBAL_ORIGIN comes back (to ArduPilot: again
every ORIGIN_RETRY_S while disarmed, see Autopilot.origin_while_disarmed).

Attitude: the mocap quaternion rotates body FLU into the mocap frame; the vehicle wants body FRD
in NED: R_ned_frd = M R_mocap_flu F, with M the mocap -> NED rotation ([mocap] rotation) and
F = diag(1, -1, -1) (FRD -> FLU).
"""

from __future__ import annotations

import asyncio
import math
import time
from typing import TYPE_CHECKING

import numpy as np
from pymavlink.dialects.v20 import common as mav

from gcs.io.mavlink.link import VehicleLink
from gcs.io.mocap import MocapTracker
from gcs.settings import Settings

if TYPE_CHECKING:
    from gcs.daemon import ControlLoop

FRD_TO_FLU = np.diag([1.0, -1.0, -1.0])
ORIGIN_RETRY_S = 2.0


def quat_to_matrix(q_wxyz: np.ndarray) -> np.ndarray:
    """(N, 4) unit quaternions [w, x, y, z] -> (N, 3, 3) rotation matrices."""
    q = q_wxyz / np.linalg.norm(q_wxyz, axis=1, keepdims=True)
    w, x, y, z = q.T
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
        np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
        np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
    ], 1)


def matrix_to_quat(r: np.ndarray) -> np.ndarray:
    """(N, 3, 3) rotations -> (N, 4) quaternions [w, x, y, z], w >= 0."""
    w = np.sqrt(np.maximum(0.0, 1.0 + r[:, 0, 0] + r[:, 1, 1] + r[:, 2, 2])) / 2
    x = np.sqrt(np.maximum(0.0, 1.0 + r[:, 0, 0] - r[:, 1, 1] - r[:, 2, 2])) / 2
    y = np.sqrt(np.maximum(0.0, 1.0 - r[:, 0, 0] + r[:, 1, 1] - r[:, 2, 2])) / 2
    z = np.sqrt(np.maximum(0.0, 1.0 - r[:, 0, 0] - r[:, 1, 1] + r[:, 2, 2])) / 2
    x = np.copysign(x, r[:, 2, 1] - r[:, 1, 2])
    y = np.copysign(y, r[:, 0, 2] - r[:, 2, 0])
    z = np.copysign(z, r[:, 1, 0] - r[:, 0, 1])
    return np.stack([w, x, y, z], 1)


def ned_frd(q_mocap_flu: np.ndarray, mocap_to_ned: np.ndarray) -> np.ndarray:
    """(N, 4) mocap attitudes -> (N, 3, 3) body FRD -> NED rotations."""
    frd_to_ned: np.ndarray = mocap_to_ned @ quat_to_matrix(q_mocap_flu) @ FRD_TO_FLU
    return frd_to_ned


def euler_zyx(r: np.ndarray) -> np.ndarray:
    """(N, 3, 3) body -> NED rotations -> (N, 3) roll, pitch, yaw [rad] (aerospace ZYX)."""
    roll = np.arctan2(r[:, 2, 1], r[:, 2, 2])
    pitch = -np.arcsin(np.clip(r[:, 2, 0], -1.0, 1.0))
    yaw = np.arctan2(r[:, 1, 0], r[:, 0, 0])
    return np.stack([roll, pitch, yaw], 1)


async def forward_mocap(settings: Settings, loop: ControlLoop, tracker: MocapTracker) -> None:
    """Forever, at ``mocap.forward_rate_hz``: every vehicle with a fresh mocap body gets its pose
    in its own frame (the inverse of the daemon's vehicle -> fleet transform)."""
    links: list[VehicleLink] = loop.links
    mode, period = settings.mocap.forward, 1.0 / settings.mocap.forward_rate_hz
    pending: set[asyncio.Task[None]] = set()
    mocap_to_ned = np.array(settings.mocap.rotation, dtype=float)
    lat, lon = (settings.fleet.origin or (0.0, 0.0, 0.0))[:2]
    asked = np.full(len(links), -math.inf)
    while True:
        await asyncio.sleep(period)
        fresh = (tracker.age_s() <= settings.mocap.timeout_s) \
            & np.isfinite(tracker.quat_wxyz).all(axis=1)
        if not fresh.any():
            continue
        pos = tracker.filter.pos_m.copy()
        local = pos.copy()
        back = np.swapaxes(loop.frame_rot_ne, 1, 2)
        local[:, :2] = np.einsum("nij,nj->ni", back, pos[:, :2] - loop.frame_off_ne_m)
        local[:, 2] = pos[:, 2] + loop.frame_ground_d_m
        rot = ned_frd(np.where(fresh[:, None], tracker.quat_wxyz, [[1.0, 0, 0, 0]]),
                      mocap_to_ned)
        usec = time.monotonic_ns() // 1000
        rpy, quat = euler_zyx(rot), matrix_to_quat(rot)
        now = tracker._now_s()
        for i in np.flatnonzero(fresh):
            link = links[i]
            x, y, z = (float(v) for v in local[i])
            if mode == "vision_position_estimate":
                link.send(mav.MAVLink_vision_position_estimate_message(
                    usec, x, y, z, *(float(v) for v in rpy[i])))
            else:
                nan = math.nan
                link.send(mav.MAVLink_odometry_message(
                    usec, mav.MAV_FRAME_LOCAL_FRD, mav.MAV_FRAME_BODY_FRD, x, y, z,
                    [float(v) for v in quat[i]], nan, nan, nan, nan, nan, nan,
                    [nan] + [0.0] * 20, [nan] + [0.0] * 20, 0, mav.MAV_ESTIMATOR_TYPE_MOCAP,
                    0))
            wants_origin = link.telemetry.origin_geo is None or (
                link.autopilot.origin_while_disarmed and not link.telemetry.armed)
            if wants_origin and now - asked[i] > ORIGIN_RETRY_S:
                asked[i] = now
                link.send(mav.MAVLink_set_gps_global_origin_message(
                    link.sys_id, round(lat * 1e7), round(lon * 1e7), 0, usec))
                task = asyncio.create_task(link.autopilot.request_origin(link))
                pending.add(task)
                task.add_done_callback(pending.discard)
