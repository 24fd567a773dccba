"""Mocap forwarded by the daemon is all a GPS-less ArduCopter has to fly on (make test-sitl).

ArduCopter SITL with GPS off and EKF3 on external navigation (extnav.parm). The test makes the
"mocap" from the simulator's true state (SIM_STATE, lat_int/lon_int, roll/pitch/yaw) and sends it
to the daemon's mocap port in the wire format of docs/mocap.md (ENU, body FLU); the daemon
forwards VISION_POSITION_ESTIMATE and gives the vehicle its EKF origin.
"""

from __future__ import annotations

import json
import time

import numpy as np
import pytest

from gcs.io.geo import fleet_ned_of
from gcs.io.ports import free_udp_port
from tests.sitl.ardupilot import ARDUPILOT_SITL, arducopters
from tests.sitl.head_on import run_daemon
from tests.sitl.mocap import MocapFromTruth, forwarding_config, rot_ned_frd_of_euler

pytestmark = [pytest.mark.sitl, pytest.mark.timeout(600)]
HOME = (-35.363261, 149.165230, 584.0)
LEG = """vehicle 1, start => (0, 0);
takeoff 1, alt => 1.5;
goto 1, (2, 0), speed => 1.0;
arrive 1, timeout => 30;
hover 1, 1;
land 1;
"""


def test_gps_less_arducopter_flies_a_leg_on_forwarded_mocap_alone(tmp_path):
    mission = tmp_path / "leg.mission"
    mission.write_text(LEG)
    mocap_port = free_udp_port()
    mocap = MocapFromTruth(mocap_port, HOME)
    extnav = str(ARDUPILOT_SITL.parent / "extnav.parm")
    try:
        with arducopters([HOME], tmp_path, extra_defaults=(extnav,)) as (ap,):
            ap.link.on_sim_state = lambda m: mocap.send(
                m.lat_int * 1e-7, m.lon_int * 1e-7, m.alt,
                rot_ned_frd_of_euler(m.roll, m.pitch, m.yaw))
            ap.link.set_param("SIM_SPEEDUP", 1.0)
            config = forwarding_config(tmp_path, HOME, mocap_port, f"udpin:127.0.0.1:{ap.gcs_port}")
            result = run_daemon(config, mission, timeout_s=240)
            time.sleep(3.0)
            truth = ap.link.truth
    finally:
        mocap.close()
    assert result.returncode == 0, (result.stderr[-3000:], truth.texts[-15:])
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
