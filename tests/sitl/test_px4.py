"""Real PX4 SITL (SIH), cold-started, flown by ``python -m gcs run --config`` (make test-sitl).

The truth is each instance's HIL_STATE_QUATERNION on its SIH link, read by the test. Flown at
2.5 m: on GPS + baro PX4's height estimate is 0.2-1 m off below 1.5 m (tools/px4/README.md).
"""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from gcs.log.flightlog import read_log
from gcs.mission import load_mission
from tests.sitl.ardupilot import REPO, arducopters
from tests.sitl.head_on import check_head_on, fleet_config, homes_at_starts, run_daemon
from tests.sitl.px4 import px4s

pytestmark = [pytest.mark.sitl, pytest.mark.timeout(600)]
FLEET_ORIGIN = (47.397742, 8.545594, 489.4)
ALT_M = 2.5
#: On GPS the PX4 tests fly d_sep 1.5 m, and check_head_on holds the truth to those 1.5 m (the
#: d_sep flown, read from the log). At the thesis's 1.0 m, PX4's GPS estimate error (0.3-1.2 m,
#: its README) gave 0.80 m true for 1.07 m believed; at 1.5 m the PX4 + ArduCopter pair is still
#: 0.05-0.2 m short of it in 2 of 4 runs (docs/autopilots.md).
GPS_MARGIN = "[drca]\nd_sep_m = 1.5\n"


def _scenario1_at(tmp_path, alt_m: float):
    text = (REPO / "missions/scenario1_head_on.mission").read_text()
    path = tmp_path / "scenario1_head_on.mission"
    path.write_text(text.replace("my $alt = 1.0;", f"my $alt = {alt_m};"))
    return path


def test_scenario1_two_px4_at_separate_homes_pass_left_and_land(tmp_path):
    path = _scenario1_at(tmp_path, ALT_M)
    mission = load_mission(path)
    with px4s(homes_at_starts(mission, FLEET_ORIGIN), tmp_path) as vehicles:
        config = fleet_config(tmp_path, [v.endpoint for v in vehicles], FLEET_ORIGIN,
                              extra=GPS_MARGIN)
        result = run_daemon(config, path, timeout_s=240)
        time.sleep(2.0)
        truths = [v.link.truth for v in vehicles]
    print(check_head_on(result, mission, truths, FLEET_ORIGIN, min_alt_m=ALT_M - 0.5,
                        save_to=tmp_path / "truth.npz"))


def test_px4_and_arducopter_head_on_in_one_fleet_frame(tmp_path):
    path = _scenario1_at(tmp_path, ALT_M)
    mission = load_mission(path)
    homes = homes_at_starts(mission, FLEET_ORIGIN)
    with px4s(homes[:1], tmp_path) as (px4,), \
            arducopters(homes[1:], tmp_path, first_sys_id=2) as (ap,):
        ap.real_time()
        config = fleet_config(tmp_path, [px4.endpoint, f"udpin:127.0.0.1:{ap.gcs_port}"],
                              FLEET_ORIGIN, extra=GPS_MARGIN)
        result = run_daemon(config, path, timeout_s=240)
        time.sleep(2.0)
        truths = [px4.link.truth, ap.link.truth]
    print(check_head_on(result, mission, truths, FLEET_ORIGIN, min_alt_m=ALT_M - 0.5,
                        save_to=tmp_path / "truth.npz"))


def test_px4_default_offboard_loss_action_is_refused_before_arming(tmp_path):
    path = _scenario1_at(tmp_path, ALT_M)
    mission = load_mission(path)
    with px4s(homes_at_starts(mission, FLEET_ORIGIN)[:1], tmp_path) as (px4,):
        one = tmp_path / "one.mission"
        one.write_text("vehicle 1, start => (-5, -5);\ntakeoff 1, alt => 2.5;\nland 1;\n")
        config = fleet_config(tmp_path, [px4.endpoint], FLEET_ORIGIN, failsafe="check")
        result = run_daemon(config, one, timeout_s=120)
        truth = px4.link.truth
    assert result.returncode == 2, result.stderr[-2000:]
    last = result.stderr.strip().splitlines()[-1]
    assert "vehicle 1: PX4 parameter COM_OBL_RC_ACT is 0, expected 4 or 5" in last, last
    assert not truth.ever_armed


def test_daemon_frozen_2_s_px4s_hold_not_rtl_and_are_landed_after(tmp_path):
    path = _scenario1_at(tmp_path, ALT_M)
    mission = load_mission(path)
    with px4s(homes_at_starts(mission, FLEET_ORIGIN), tmp_path) as vehicles:
        config = fleet_config(tmp_path, [v.endpoint for v in vehicles], FLEET_ORIGIN,
                              extra=GPS_MARGIN)
        proc = subprocess.Popen([sys.executable, "-m", "gcs", "run", "--config", str(config),
                                 "--mission", str(path), "--json"], cwd=REPO, text=True,
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE)
        try:
            deadline = time.monotonic() + 120
            while time.monotonic() < deadline:       # LOG_DIR/MISSION_run_UTC.mcap (cli.md)
                logs = sorted(tmp_path.glob("scenario1_head_on_run_*.mcap"))
                if logs and _mission_phase(logs[-1], "goto"):
                    break
                time.sleep(1.0)
            time.sleep(2.0)                          # flying toward each other
            proc.send_signal(signal.SIGSTOP)
            time.sleep(2.0)
            proc.send_signal(signal.SIGCONT)
            out, err = proc.communicate(timeout=120)
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.communicate()
        time.sleep(4.0)                              # PX4 disarms 2 s after "Landing detected"
        truths = [v.link.truth for v in vehicles]
    assert proc.returncode == 1, err[-2000:]
    summary = json.loads(out)
    assert not summary["completed"] and "no setpoints for 2." in summary["failed"], summary
    events = read_log(summary["log"]).events
    modes = [e["mode"] for e in events if e["kind"] == "mode_changed"]
    assert "AUTO.RTL" not in modes, modes
    # PX4 holds (COM_OBL_RC_ACT 5, set by the daemon) and returns to OFFBOARD when setpoints
    # come back, often between two 1 Hz heartbeats: the daemon reports the gap itself
    failed = {e["vehicle"] for e in events if e["kind"] in ("setpoint_gap", "unexpected_mode")}
    assert failed == {1, 2}, events
    assert "AUTO.LAND" in modes                      # the daemon landed them afterwards
    for k, truth in enumerate(truths):
        track = truth.ned_m(FLEET_ORIGIN)
        height = track[0, 2] - track[:, 2]
        assert height.max() < ALT_M + 1.0, f"vehicle {k + 1} climbed to {height.max():.2f} m"
        assert height[-1] < 0.3 and not truth.armed_now, (k + 1, height[-1], truth.armed_t_s)
    assert "vehicle 1: no setpoints for 2." in err, err[-2000:]


def _mission_phase(log_path, phase: str) -> bool:
    """Has the daemon's flight log (being written) reached ``phase`` for some vehicle?"""
    if not log_path.exists():
        return False
    try:
        log = read_log(log_path)
    except Exception:                               # mid-write: not yet readable
        return False
    return phase in set(np.asarray(log.labels.get("phase", [])).ravel().tolist())
