"""Mocap frames folded into the tracker with numba: ``MocapTracker._use_bodies`` in one pass.

The numpy method is the reference: ``gcs.io.mocap.CompiledMocapTracker`` is that class with the
method replaced by :func:`use_bodies`, reading the datagram's bodies
(docs/mocap.md's layout) straight from its bytes and updating the same arrays (the alpha-beta
filter, the attitudes, the arrival times and lateness) and counters (unknown, implausible
bodies). tests/property/test_mocap_kernel.py feeds both the same hostile frame sequences and
compares every array and counter: exactly on the rotations a lab configures (axes permuted
and flipped, VICON's ENU -> NED among them), to 1e-9 on any other (the reference's
``pos @ R.T`` is BLAS's, which may fuse a multiply and an add).

Why: the reference is about 40 numpy calls and a Python lookup per body; at 100 bodies at
100 Hz it took 0.37 ms per frame after the datagram's arrival on this machine's cold caches
(docs/daemon.md), and every frame that starts a tick waits for it. Per body, in the frame's
order, as the reference: tracked and finite in the frame, a configured body (else counted
unknown), the rotation into NED, the plausibility gate against the filter's state before the
frame (else counted implausible); then the filter update of the bodies that passed, from the
state before the frame, duplicates of a body in one frame written in order (the last one
stays, as numpy's fancy assignment leaves it).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from drca_common.mocap_wire import BODY_DTYPE, FLAG_TRACKED, HEADER, encode_frame
from gcs.kernels.gate_numba import jump_ok, position_ok

HEADER_SIZE = HEADER.size
_BODY = BODY_DTYPE.itemsize
_POSE = BODY_DTYPE.fields["pos"][1]
"""Offset of x in a body; y, z and the quaternion (w, x, y, z) follow, float32 each."""
assert _POSE == 4 and BODY_DTYPE.fields["quat"][1] == _POSE + 12
#: Body ids are u16: ``row_of`` has a row per possible id (-1: not configured).
BODY_IDS = 1 << 16


@numba.njit(cache=True)
def _use(raw, count, row_of, rot, off, limits, frame_t_s, f_pos, f_vel, f_t, gains, quat,
         rx_t, late, rx_s, late_s, counts):
    """The bodies of ``raw`` (a checked datagram, ``count`` bodies) into the state arrays;
    counts[0] += unknown, counts[1] += implausible; returns how many updated the state."""
    alpha, beta, min_dt_s, reset_after_s = gains[0], gains[1], gains[2], gains[3]
    pose = np.empty(28, np.uint8)
    values = pose.view(np.float32)          # little-endian, as the wire (x86, ARM)
    rows = np.empty(count, np.int64)
    ned = np.empty((count, 3))
    att = np.empty((count, 4))
    m = 0
    for k in range(count):
        o = HEADER_SIZE + k * _BODY
        body_id = np.int64(raw[o]) | (np.int64(raw[o + 1]) << 8)
        flags = np.int64(raw[o + 2]) | (np.int64(raw[o + 3]) << 8)
        for b in range(28):
            pose[b] = raw[o + _POSE + b]
        x, y, z = np.float64(values[0]), np.float64(values[1]), np.float64(values[2])
        if (flags & FLAG_TRACKED) == 0 or not (math.isfinite(x) and math.isfinite(y)
                                               and math.isfinite(z)):
            continue
        i = row_of[body_id]
        if i < 0:
            counts[0] += 1
            continue
        p0 = x * rot[0, 0] + y * rot[0, 1] + z * rot[0, 2] + off[0]
        p1 = x * rot[1, 0] + y * rot[1, 1] + z * rot[1, 2] + off[1]
        p2 = x * rot[2, 0] + y * rot[2, 1] + z * rot[2, 2] + off[2]
        ok = position_ok(p0, p1, p2, limits) and jump_ok(     # against the filter's state
            p0, p1, p2, f_pos[i, 0], f_pos[i, 1], f_pos[i, 2], frame_t_s - f_t[i], limits)
        if not ok:
            counts[1] += 1
            continue
        rows[m] = i
        ned[m, 0], ned[m, 1], ned[m, 2] = p0, p1, p2
        for c in range(4):
            att[m, c] = np.float64(values[3 + c])
        m += 1
    # AlphaBetaFilter.update: every body's new state from the state before the frame
    new_pos, new_vel = np.empty((m, 3)), np.empty((m, 3))
    write = np.zeros(m, np.bool_)
    for j in range(m):
        i = rows[j]
        dt_s = frame_t_s - f_t[i]
        if not math.isfinite(dt_s) or dt_s > reset_after_s:      # restart
            write[j] = True
            for c in range(3):
                new_pos[j, c], new_vel[j, c] = ned[j, c], 0.0
        elif dt_s >= min_dt_s:                                  # fresh
            write[j] = True
            for c in range(3):
                pred = f_pos[i, c] + f_vel[i, c] * dt_s
                resid = ned[j, c] - pred
                new_pos[j, c] = pred + alpha * resid
                new_vel[j, c] = f_vel[i, c] + (beta / dt_s) * resid
    for j in range(m):
        i = rows[j]
        if write[j]:
            for c in range(3):
                f_pos[i, c], f_vel[i, c] = new_pos[j, c], new_vel[j, c]
            f_t[i] = frame_t_s
        for c in range(4):
            quat[i, c] = att[j, c]
        rx_t[i] = rx_s
        late[i] = late_s
    return m


def use_bodies(data: bytes, row_of: np.ndarray, rot: np.ndarray, off: np.ndarray,
               limits: np.ndarray, frame_t_s: float, f_pos: np.ndarray, f_vel: np.ndarray,
               f_t: np.ndarray, gains: np.ndarray, quat: np.ndarray, rx_t: np.ndarray,
               late: np.ndarray, rx_s: float, late_s: float, counts: np.ndarray) -> int:
    """The bodies of ``data`` (a datagram ``decode_header`` accepted) into the state arrays,
    in place: the filter's (f_pos, f_vel (N, 3), f_t (N,)), the attitudes (N, 4), arrivals
    and lateness (N,). row_of: (65536,) int64, each body id's row (-1: none); rot (3, 3), off
    (3,): mocap -> NED; limits: the Plausibility's (horizontal_m, up_min_m, up_max_m,
    max_speed_m_s, jump_slack_m); gains: the filter's (alpha, beta, min_dt_s, reset_after_s);
    counts (2,) int64 += (unknown, implausible). Returns how many bodies updated the state."""
    return int(_use(np.frombuffer(data, np.uint8), (len(data) - HEADER_SIZE) // _BODY, row_of,
                    rot, off, limits, frame_t_s, f_pos, f_vel, f_t, gains, quat, rx_t, late,
                    rx_s, late_s, counts))


def warm_up() -> None:
    """Compile (or load from the cache) the pass now, on the signature a frame calls it with."""
    data = encode_frame(0, 0, np.array([1]), np.zeros((1, 3)), np.array([[1.0, 0, 0, 0]]))
    row_of = np.full(BODY_IDS, -1, np.int64)
    row_of[1] = 0
    use_bodies(data, row_of, np.eye(3), np.zeros(3), np.array([1000.0, -5.0, 500.0, 30.0, 0.05]),
               0.0, np.zeros((1, 3)), np.zeros((1, 3)), np.full(1, -np.inf),
               np.array([0.3, 0.128, 1e-3, 0.5]), np.zeros((1, 4)), np.zeros(1), np.zeros(1),
               0.0, 0.0, np.zeros(2, np.int64))
