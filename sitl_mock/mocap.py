"""Motion-capture emulator: every vehicle as a rigid body, in a z-up mocap frame, over UDP.

The pure part (:func:`ned_to_mocap`, :func:`body_quat_mocap`, :class:`MocapEmulator`) turns
fleet state into wire frames (drca_common/mocap_wire.py) with seeded noise and dropped frames; the
:class:`MocapPublisher` sends them after the configured latency. Frames: docs/mocap.md.

Mocap frame: z up, origin at NED ``origin_ned_m``, axes = ENU (x east, y north; VICON style)
turned by ``yaw_deg`` about z:  p_mocap = R (p_ned - origin),  R = Rz(yaw)^T NED_TO_ENU, so the
ground station recovers p_ned = R^T p_mocap + origin (its mocap.rotation = R^T, offset = origin).
Body axes are FLU (x forward, y left, z up).
"""

from __future__ import annotations

import asyncio
import math
from collections.abc import Callable

import numpy as np

from drca_common.mocap_wire import encode_frame
from sitl_mock.config import MocapConfig

NED_TO_ENU = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
_Q_NED_TO_ENU = np.array([0.0, math.sqrt(0.5), math.sqrt(0.5), 0.0])
"""Rotation taking NED vectors to ENU: 180 degrees about (1, 1, 0)/sqrt 2 [w, x, y, z]."""
_Q_FLU_TO_FRD = np.array([0.0, 1.0, 0.0, 0.0])
"""180 degrees about x [w, x, y, z]."""


def rz(yaw_rad: float) -> np.ndarray:
    """Counter-clockwise rotation about z (3, 3)."""
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def ned_to_mocap_rotation(yaw_deg: float) -> np.ndarray:
    """R (3, 3): NED vectors -> mocap-frame coordinates (axes = ENU turned by yaw_deg)."""
    return rz(math.radians(yaw_deg)).T @ NED_TO_ENU


def ned_to_mocap(pos_ned_m: np.ndarray, yaw_deg: float, origin_ned_m: np.ndarray) -> np.ndarray:
    """(N, 3) NED positions [m] -> mocap frame [m]."""
    return (pos_ned_m - origin_ned_m) @ ned_to_mocap_rotation(yaw_deg).T


def quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product of (..., 4) quaternions [w, x, y, z]."""
    aw, ax, ay, az = np.moveaxis(a, -1, 0)
    bw, bx, by, bz = np.moveaxis(b, -1, 0)
    return np.stack([aw * bw - ax * bx - ay * by - az * bz,
                     aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx,
                     aw * bz + ax * by - ay * bx + az * bw], axis=-1)


def quat_frd_to_ned(roll_rad: np.ndarray, pitch_rad: np.ndarray, yaw_rad: np.ndarray
                    ) -> np.ndarray:
    """(N, 4) attitude [w, x, y, z; body FRD -> NED] from ZYX Euler angles [rad]."""
    cr, sr = np.cos(roll_rad / 2), np.sin(roll_rad / 2)
    cp, sp = np.cos(pitch_rad / 2), np.sin(pitch_rad / 2)
    cy, sy = np.cos(yaw_rad / 2), np.sin(yaw_rad / 2)
    return np.stack([cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
                     cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy], axis=-1)


def body_quat_mocap(roll_rad: np.ndarray, pitch_rad: np.ndarray, yaw_rad: np.ndarray,
                    frame_yaw_deg: float) -> np.ndarray:
    """(N, 4) attitude [w, x, y, z; body FLU -> mocap frame]."""
    half = -math.radians(frame_yaw_deg) / 2  # vectors are expressed in axes turned by +yaw
    q_frame = np.array([math.cos(half), 0.0, 0.0, math.sin(half)])
    q = quat_mul(_Q_NED_TO_ENU, quat_mul(quat_frd_to_ned(roll_rad, pitch_rad, yaw_rad),
                                         _Q_FLU_TO_FRD))
    q = quat_mul(q_frame, q)
    return q * np.where(q[:, :1] < 0, -1.0, 1.0)  # w >= 0, a convention only


class MocapEmulator:
    """Builds wire frames; owns the frame counter and the seeded generator."""

    def __init__(self, cfg: MocapConfig, body_ids: np.ndarray) -> None:
        self.cfg = cfg
        self.body_ids = np.asarray(body_ids)
        self.rng = np.random.default_rng(cfg.seed)
        self.frame_number = 0
        self.dropped = 0
        self._origin = np.asarray(cfg.origin_ned_m, dtype=float)

    def frame(self, timestamp_us: int, pos_ned_m: np.ndarray, roll_rad: np.ndarray,
              pitch_rad: np.ndarray, yaw_rad: np.ndarray) -> bytes | None:
        """The next frame's bytes, or None when this frame is dropped (its number is skipped)."""
        self.frame_number += 1
        if self.cfg.drop_prob and self.rng.random() < self.cfg.drop_prob:
            self.dropped += 1
            return None
        pos = ned_to_mocap(pos_ned_m, self.cfg.yaw_deg, self._origin)
        if self.cfg.noise_std_m:
            pos = pos + self.rng.normal(0.0, self.cfg.noise_std_m, pos.shape)
        quat = body_quat_mocap(roll_rad, pitch_rad, yaw_rad, self.cfg.yaw_deg)
        return encode_frame(self.frame_number, timestamp_us, self.body_ids, pos, quat)


Snapshot = Callable[[], tuple[float, np.ndarray, np.ndarray, np.ndarray, np.ndarray,
                              np.ndarray]]
"""Returns (t_s, pos_ned_m (N, 3), vel_ned_m_s (N, 3), roll, pitch, yaw (N,)): the fleet's newest
physics state and the loop time it was computed at."""


class _Sender(asyncio.DatagramProtocol):
    def __init__(self) -> None:
        self.errors = 0

    def error_received(self, exc: Exception) -> None:
        self.errors += 1  # nobody listening (ICMP port unreachable): keep publishing


class MocapPublisher:
    """Async context manager: a UDP socket that publishes frames at cfg.rate_hz."""

    def __init__(self, cfg: MocapConfig, body_ids: np.ndarray, snapshot: Snapshot,
                 speedup: float = 1.0) -> None:
        self.emulator = MocapEmulator(cfg, body_ids)
        self.speedup = speedup
        """Simulated seconds per second of the loop's clock (sitl-mock --speedup)."""
        self.cfg = cfg
        self.sent = 0
        self._snapshot = snapshot
        self._transport: asyncio.DatagramTransport | None = None
        self._protocol = _Sender()
        self._pending: set[asyncio.TimerHandle] = set()

    async def __aenter__(self) -> MocapPublisher:
        loop = asyncio.get_running_loop()
        self._transport, _ = await loop.create_datagram_endpoint(
            lambda: self._protocol, remote_addr=self.cfg.target)
        return self

    async def __aexit__(self, *exc: object) -> None:
        for handle in self._pending:
            handle.cancel()
        self._pending.clear()
        if self._transport is not None:
            self._transport.close()
            self._transport = None

    async def run(self) -> None:
        """Publish until cancelled; overrun frames are skipped, not queued."""
        loop = asyncio.get_running_loop()
        period = 1.0 / self.cfg.rate_hz
        deadline = loop.time()
        while True:
            self._publish(loop)
            deadline += period
            now = loop.time()
            if deadline < now:
                deadline = now + period
            await asyncio.sleep(deadline - now)

    def _publish(self, loop: asyncio.AbstractEventLoop) -> None:
        t_s, pos, vel, roll, pitch, yaw = self._snapshot()
        # the loop's clock (time.monotonic in production): frames keep the simulation's time
        # when the loop's is virtual (tests/virtual). The pose is the physics state carried to
        # the frame's time at its velocity: a simulator starved for tens of ms would otherwise
        # send one pose under new timestamps, a frozen body to the daemon's velocity monitor,
        # which a real mocap system (a measurement per frame) never shows. The stamp is in
        # simulated time (the mocap system is part of the simulated world): stamped in loop
        # time, at --speedup 0.5 the frames gave every body half its velocity
        now_s = loop.time()
        pos = pos + vel * (max(now_s - t_s, 0.0) * self.speedup)
        data = self.emulator.frame(round(now_s * self.speedup * 1e6), pos, roll, pitch, yaw)
        if data is None:
            return
        if self.cfg.latency_s <= 0:
            self._send(data)
            return
        handle: asyncio.TimerHandle | None = None

        def fire() -> None:
            self._pending.discard(handle)
            self._send(data)

        handle = loop.call_later(self.cfg.latency_s, fire)
        self._pending.add(handle)

    def _send(self, data: bytes) -> None:
        if self._transport is not None and not self._transport.is_closing():
            self._transport.sendto(data)
            self.sent += 1
