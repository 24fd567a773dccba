"""The realistic sitl-mock process over loopback UDP, driven by mavutil as a GCS would: what
the real ArduCopter / PX4 do at start-up, in the air and after touchdown (docs/sitl_mock.md)."""

from __future__ import annotations

import math
import subprocess
import sys
import time

import pytest
from pymavlink import mavutil

from gcs.io.ports import free_udp_ports
from tests.integration import mavutil_client as mc
from tests.integration.sitl_net import LOCALHOST

pytestmark = [pytest.mark.integration, pytest.mark.timeout(90)]
M = mavutil.mavlink


def start(*argv: str) -> tuple[subprocess.Popen[str], int]:
    gcs = free_udp_ports(2)
    proc = subprocess.Popen([sys.executable, "-m", "sitl_mock", "--base-port", "0", "--gcs",
                             f"{LOCALHOST}:{gcs}", *argv], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    assert proc.stdout is not None and "realistic" in proc.stdout.readline()
    return proc, gcs


def stop(proc: subprocess.Popen[str]) -> None:
    proc.terminate()
    _, err = proc.communicate(timeout=10)
    assert proc.returncode == 0 and "Traceback" not in err, err


def test_ardupilot_two_vehicles_own_origins_and_streams_only_on_request():
    proc, gcs = start("--autopilot", "ardupilot", "--start", "0,0;14,0", "--ekf-warmup-s", "2")
    ms = []
    try:
        ms = [mc.connect(f"udpin:{LOCALHOST}:{gcs + i}") for i in (0, 1)]
        kinds: set[str] = set()
        mc.pump(ms[0], 1.0, until=lambda x: kinds.add(x.get_type()) and False)
        assert kinds <= {"HEARTBEAT", "TIMESYNC", "STATUSTEXT"}, kinds
        local, origin = [], []
        for m in ms:
            lpn_id = M.MAVLINK_MSG_ID_LOCAL_POSITION_NED
            assert mc.command(m, M.MAV_CMD_SET_MESSAGE_INTERVAL, lpn_id, 1e5) == 0
            local.append(mc.last(m, "LOCAL_POSITION_NED", 4.0))
            m.mav.command_long_send(1 + ms.index(m), 1, M.MAV_CMD_REQUEST_MESSAGE, 0,
                                    M.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN, 0, 0, 0, 0, 0, 0)
            origin.append(mc.last(m, "GPS_GLOBAL_ORIGIN", 2.0))
        assert all(math.hypot(lp.x, lp.y) < 0.05 for lp in local)  # each at its own (0, 0)
        dn = math.radians((origin[1].latitude - origin[0].latitude) / 1e7) * 6378137.0
        assert dn == pytest.approx(14.0, abs=0.05)
    finally:
        for m in ms:
            m.close()
        stop(proc)


def test_px4_offboard_flight_disarm_refused_until_the_land_detector():
    proc, gcs = start("--autopilot", "px4", "--ekf-warmup-s", "1")
    m = None
    try:
        m = mc.connect(f"udpin:{LOCALHOST}:{gcs}")
        lpn = mc.last(m, "LOCAL_POSITION_NED")
        assert -0.55 < lpn.z < -0.1  # PX4's ground z offset
        mc.pump(m, 1.5, vel=(0.0, 0.0, 0.0), rate_hz=20)
        assert mc.command(m, M.MAV_CMD_DO_SET_MODE, 129, 6, 0) == M.MAV_RESULT_ACCEPTED
        assert mc.command(m, M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == M.MAV_RESULT_ACCEPTED
        up = mc.pump(m, 12.0, vel=(0.0, 0.0, -1.0), rate_hz=20,
                     until=lambda x: x.get_type() == "LOCAL_POSITION_NED" and x.z < -2.0)
        assert up is not None
        down = mc.pump(m, 15.0, vel=(0.0, 0.0, 0.7), rate_hz=20,
                       until=lambda x: x.get_type() == "LOCAL_POSITION_NED" and x.z > -0.45
                       and abs(x.vz) < 0.05)
        assert down is not None
        t_td, refused = time.monotonic(), 0
        while time.monotonic() - t_td < 10.0:
            result = mc.command(m, M.MAV_CMD_COMPONENT_ARM_DISARM, 0)
            if result == M.MAV_RESULT_ACCEPTED:
                break
            assert result == M.MAV_RESULT_TEMPORARILY_REJECTED
            refused += 1
            mc.pump(m, 0.3, vel=(0.0, 0.0, 0.7), rate_hz=20)
        assert result == M.MAV_RESULT_ACCEPTED and refused >= 5  # ≥ 3.8 s of refusals
    finally:
        if m is not None:
            m.close()
        stop(proc)
