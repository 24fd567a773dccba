"""Mocap made by the test from a simulator's true state, sent to the daemon's mocap port.

The wire format is docs/mocap.md's: ENU position, body-FLU quaternion. The true state comes in as
geodetic position and the body FRD -> NED rotation (ArduPilot SIM_STATE, PX4 SIH
HIL_STATE_QUATERNION); the fleet frame is the local NED frame at ``origin``.
"""

from __future__ import annotations

import math
import socket
import threading
import time
from pathlib import Path

import numpy as np

from drca_common.mocap_wire import encode_frame
from gcs.io.geo import fleet_ned_of
from gcs.io.mocap_forward import matrix_to_quat, quat_to_matrix
from gcs.settings import ENU_TO_NED

FRD_TO_FLU = np.diag([1.0, -1.0, -1.0])


def rot_ned_frd_of_euler(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """(3, 3) body FRD -> NED rotation of aerospace ZYX angles [rad]."""
    cr, sr, cp, sp = math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch)
    cy, sy = math.cos(yaw), math.sin(yaw)
    return np.array([[cp * cy, sr * sp * cy - cr * sy, cr * sp * cy + sr * sy],
                     [cp * sy, sr * sp * sy + cr * cy, cr * sp * sy - sr * cy],
                     [-sp, sr * cp, cr * cp]])


def rot_ned_frd_of_quat(q_wxyz: list[float]) -> np.ndarray:
    """(3, 3) body FRD -> NED rotation of a [w, x, y, z] quaternion (MAVLink attitude)."""
    return quat_to_matrix(np.asarray(q_wxyz, float)[None])[0]


class MocapFromTruth:
    """True state of one body -> one mocap frame (that body alone) to the daemon per call;
    callable from several truth threads (one per vehicle)."""

    def __init__(self, port: int, origin: tuple[float, float, float]) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.addr, self.origin, self.frames = ("127.0.0.1", port), origin, 0
        self.enu_from_ned = np.array(ENU_TO_NED)       # its own inverse
        self._lock = threading.Lock()

    def send(self, lat_deg: float, lon_deg: float, alt_m: float, r_ned_frd: np.ndarray,
             body_id: int = 1) -> None:
        n, e, d = fleet_ned_of(lat_deg, lon_deg, alt_m, self.origin)
        r_mocap_flu = self.enu_from_ned @ r_ned_frd @ FRD_TO_FLU
        with self._lock:
            self.frames += 1
            self.sock.sendto(encode_frame(self.frames, time.monotonic_ns() // 1000,
                                          np.array([body_id]), np.array([[e, n, -d]]),
                                          matrix_to_quat(r_mocap_flu[None])), self.addr)

    def close(self) -> None:
        self.sock.close()


def forwarding_config(tmp_path: Path, home: tuple[float, float, float], mocap_port: int,
                      endpoint: str) -> Path:
    """The daemon's config for one GPS-less vehicle flown on the mocap it forwards (50 Hz
    VISION_POSITION_ESTIMATE), the fleet frame at ``home``, Zenoh off."""
    config = tmp_path / "lab.toml"
    config.write_text(
        f'[gcs]\nlog_dir = "{tmp_path}"\nconnect_timeout_s = 30\nready_timeout_s = 90\n'
        f'failsafe = "set"\n[fleet]\norigin = {list(home)}\n[zenoh]\nenabled = false\n'
        f'[mocap]\nsource = "udp"\nlisten = "127.0.0.1:{mocap_port}"\n'
        f'forward = "vision_position_estimate"\nforward_rate_hz = 50\n'
        f'[[vehicle]]\nsystem_id = 1\nendpoint = "{endpoint}"\n')
    return config
