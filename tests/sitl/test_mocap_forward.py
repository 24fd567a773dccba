"""Mocap forwarded by the daemon is all a GPS-less ArduCopter has to fly on (make test-sitl).

ArduCopter SITL with GPS off and EKF3 on external navigation (extnav.parm). The test makes the
"mocap" from the simulator's true state (SIM_STATE, lat_int/lon_int, roll/pitch/yaw) and sends it
to the daemon's mocap port in the wire format of docs/mocap.md (ENU, body FLU); the daemon
forwards VISION_POSITION_ESTIMATE and gives the vehicle its EKF origin.
"""

from __future__ import annotations

import json
import math
import socket
import time

import numpy as np
import pytest

from drca_common.mocap_wire import encode_frame
from gcs.io.geo import fleet_ned_of
from gcs.io.mocap_forward import matrix_to_quat
from gcs.settings import ENU_TO_NED
from tests.sitl.ardupilot import ARDUPILOT_SITL, arducopters, free_udp_port
from tests.sitl.head_on import run_daemon

pytestmark = [pytest.mark.sitl, pytest.mark.timeout(600)]
HOME = (-35.363261, 149.165230, 584.0)
LEG = """vehicle 1, start => (0, 0);
takeoff 1, alt => 1.5;
goto 1, (2, 0), speed => 1.0;
arrive 1, timeout => 30;
hover 1, 1;
land 1;
"""


def _rot_ned_frd(roll: float, pitch: float, yaw: float) -> np.ndarray:
    cr, sr, cp, sp = math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch)
    cy, sy = math.cos(yaw), math.sin(yaw)
    return np.array([[cp * cy, sr * sp * cy - cr * sy, cr * sp * cy + sr * sy],
                     [cp * sy, sr * sp * sy + cr * cy, cr * sp * sy - sr * cy],
                     [-sp, sr * cp, cr * cp]])


class MocapFromTruth:
    """SIM_STATE -> one mocap frame (ENU position, body-FLU quaternion) to the daemon."""

    def __init__(self, port: int) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.addr, self.frames = ("127.0.0.1", port), 0
        self.enu_from_ned = np.array(ENU_TO_NED)       # its own inverse

    def __call__(self, msg) -> None:
        n, e, d = fleet_ned_of(msg.lat_int * 1e-7, msg.lon_int * 1e-7, msg.alt, HOME)
        r_mocap_flu = self.enu_from_ned @ _rot_ned_frd(msg.roll, msg.pitch, msg.yaw) \
            @ np.diag([1.0, -1.0, -1.0])
        self.frames += 1
        self.sock.sendto(encode_frame(self.frames, time.monotonic_ns() // 1000, np.array([1]),
                                      np.array([[e, n, -d]]), matrix_to_quat(r_mocap_flu[None])),
                         self.addr)

    def close(self) -> None:
        self.sock.close()


def test_gps_less_arducopter_flies_a_leg_on_forwarded_mocap_alone(tmp_path):
    mission = tmp_path / "leg.mission"
    mission.write_text(LEG)
    mocap_port = free_udp_port()
    mocap = MocapFromTruth(mocap_port)
    extnav = str(ARDUPILOT_SITL.parent / "extnav.parm")
    try:
        with arducopters([HOME], tmp_path, extra_defaults=(extnav,)) as (ap,):
            ap.link.on_sim_state = mocap
            ap.link.set_param("SIM_SPEEDUP", 1.0)
            config = tmp_path / "lab.toml"
            config.write_text(
                f'[gcs]\nlog_dir = "{tmp_path}"\nconnect_timeout_s = 30\nready_timeout_s = 90\n'
                f'failsafe = "set"\n[fleet]\norigin = {list(HOME)}\n[zenoh]\nenabled = false\n'
                f'[mocap]\nsource = "udp"\nlisten = "127.0.0.1:{mocap_port}"\n'
                f'forward = "vision_position_estimate"\nforward_rate_hz = 50\n'
                f'[[vehicle]]\nsystem_id = 1\nendpoint = "udpin:127.0.0.1:{ap.gcs_port}"\n')
            result = run_daemon(config, mission, timeout_s=240)
            time.sleep(3.0)
            truth = ap.link.truth
    finally:
        mocap.close()
    assert result.returncode == 0, result.stderr[-3000:]
    assert json.loads(result.stdout)["completed"] is True
    assert not any("GPS" in t and "using" in t for t in truth.texts), truth.texts
    assert any("external nav" in t for t in truth.texts), truth.texts[-20:]
    track = np.array([fleet_ned_of(*g, HOME) for g in truth.geo])
    height = track[0, 2] - track[:, 2]
    assert height.max() > 1.3, height.max()
    end = track[-1]
    assert np.linalg.norm(end[:2] - [2.0, 0.0]) < 0.5 and height[-1] < 0.2, end
    assert truth.ever_armed and not truth.armed_now, truth.armed_t_s
    print(f"mocap-only leg: ended at ({end[0]:.2f}, {end[1]:.2f}) m, {mocap.frames} mocap frames")
