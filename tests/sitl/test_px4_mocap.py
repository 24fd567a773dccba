"""Acceptance (d) of issue 15: a GPS-less PX4 (SIH) flies a leg on forwarded mocap alone.

PX4 SITL booted with GPS, magnetometer and baro fusion off and EKF2 on external vision (the recipe
of ../shared/tools/px4/README.md, "Mocap instead of GPS"). The test makes the mocap from the
simulator's true state (HIL_STATE_QUATERNION on the SIH link) and sends it to the daemon's mocap
port in the wire format of docs/mocap.md; the daemon forwards VISION_POSITION_ESTIMATE and gives
the vehicle its EKF origin (SET_GPS_GLOBAL_ORIGIN, altitude 0). Judged on the true state.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np
import pytest
from pymavlink import mavutil

from gcs.io.ports import free_udp_port
from gcs.log.flightlog import read_log
from tests.sitl.head_on import run_daemon
from tests.sitl.mocap import MocapFromTruth, forwarding_config, rot_ned_frd_of_quat
from tests.sitl.px4 import EV_ONLY, px4s

pytestmark = [pytest.mark.sitl, pytest.mark.timeout(600)]
HOME = (47.397742, 8.545594, 489.4)
GOAL_NE_M = (3.0, 0.0)
LEG = f"""vehicle 1, start => (0, 0);
takeoff 1, alt => 1.0;
goto 1, {GOAL_NE_M}, speed => 1.0;
arrive 1, timeout => 30;
hover 1, 1;
land 1;
"""


def test_gps_less_px4_flies_a_leg_on_forwarded_mocap_alone(tmp_path):
    mission = tmp_path / "leg.mission"
    mission.write_text(LEG)
    mocap_port = free_udp_port()
    mocap = MocapFromTruth(mocap_port, HOME)
    try:
        with px4s([HOME], tmp_path, params=EV_ONLY) as (px4,):
            px4.link.on_state = lambda m: mocap.send(
                m.lat * 1e-7, m.lon * 1e-7, m.alt * 1e-3,
                rot_ned_frd_of_quat(m.attitude_quaternion))
            config = forwarding_config(tmp_path, HOME, mocap_port, px4.endpoint)
            t0 = time.monotonic()
            result = run_daemon(config, mission, timeout_s=240)
            run_s = time.monotonic() - t0
            time.sleep(3.0)
            truth = px4.link.truth
    finally:
        mocap.close()
    assert result.returncode == 0, result.stderr[-3000:]
    summary = json.loads(result.stdout)
    assert summary["completed"] is True, summary
    track = truth.ned_m(HOME)
    height = track[0, 2] - track[:, 2]
    assert height.max() > 0.8, f"reached only {height.max():.2f} m"
    end = track[-1]
    assert np.linalg.norm(end[:2] - GOAL_NE_M) < 0.5, end
    assert height[-1] < 0.2, height[-1]
    assert truth.ever_armed and not truth.armed_now, truth.armed_t_s
    kinds = [e["kind"] for e in read_log(summary["log"]).events]
    assert "disarmed_after_landing" in kinds and "unexpected_disarm" not in kinds, kinds
    origins, fixes = _origins_and_fixes(Path(summary["log"]).with_suffix(".tlog"))
    # its EKF origin is the daemon's SET_GPS_GLOBAL_ORIGIN (fleet origin, altitude 0), and it
    # never had a GPS fix (with GPS, PX4 streams GPS_RAW_INT fix 3 at 5 Hz from 0.5 s)
    assert origins and set(origins) == {(round(HOME[0] * 1e7), round(HOME[1] * 1e7), 0)}, origins
    assert max(fixes, default=0) < 2, sorted(set(fixes))
    print(f"PX4 mocap-only leg: ended at ({end[0]:.2f}, {end[1]:.2f}) m for {GOAL_NE_M}, "
          f"peak {height.max():.2f} m; {mocap.frames} mocap frames; {len(fixes)} GPS_RAW_INT "
          f"(fix < 2); daemon run {run_s:.1f} s")


def _origins_and_fixes(tlog: Path) -> tuple[list[tuple[int, int, int]], list[int]]:
    """From the daemon's tlog: every GPS_GLOBAL_ORIGIN (lat degE7, lon degE7, alt mm) and every
    GPS_RAW_INT fix_type the vehicle sent."""
    conn = mavutil.mavlink_connection(str(tlog))
    origins, fixes = [], []
    try:
        while (msg := conn.recv_match(type=["GPS_GLOBAL_ORIGIN", "GPS_RAW_INT"])) is not None:
            if msg.get_type() == "GPS_RAW_INT":
                fixes.append(msg.fix_type)
            else:
                origins.append((msg.latitude, msg.longitude, msg.altitude))
        return origins, fixes
    finally:
        conn.close()
