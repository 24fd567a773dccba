"""The realistic sitl-mock against the measured tables, row by row, with one probe (virtual time).

Ranges are the real autopilots' (../shared/tools/ardupilot/README.md, ../shared/tools/px4/
README.md), widened only by the probe's own sampling (message period, retry interval).
"""

from __future__ import annotations

import math

import pytest
from pymavlink.dialects.v20 import common as mav

from sitl_mock.params import bytewise_to_int
from tests.unit.sitl_probe import (
    ACCEPTED,
    ARM,
    ESS,
    LAND,
    LPN,
    PX4_HOLD,
    REQUEST,
    SET_MODE,
    TAKEOFF,
    Probe,
)

FAILED, TEMP_REJECTED = mav.MAV_RESULT_FAILED, mav.MAV_RESULT_TEMPORARILY_REJECTED
ORIGIN = mav.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN


def ap(**kw) -> Probe:
    """ArduPilot with the EKF origin after 1 s (the 28 s row has its own test)."""
    return Probe("ardupilot", warmup_s=kw.pop("warmup_s", 1.0), **kw)


def px4(**kw) -> Probe:
    """PX4 ready to arm after 1 s (the start-up rows have their own test)."""
    return Probe("px4", warmup_s=1.0, **kw)


# ------------------------------------------------------------------------------ ArduPilot
def test_ap_startup_nothing_streams_until_requested_and_no_position_before_the_origin():
    p = Probe("ardupilot")  # the measured 28 s warm-up
    rates = p.rates_hz(5.0)
    assert set(rates) == {"HEARTBEAT", "TIMESYNC"} and rates["HEARTBEAT"] == pytest.approx(1, 0.2)
    assert p.request(LPN, 50.0) == ACCEPTED
    t_origin = p.until(lambda: p.first("LOCAL_POSITION_NED") < math.inf, 40.0)
    assert 27.5 <= t_origin <= 28.5  # "local position ≈28 s after boot (EKF origin)"
    assert "EKF3 IMU0 origin set" in p.texts()
    p.ls.run(49.5 - p.ls.t_s)
    assert "EKF3 IMU0 is using GPS" not in p.texts()
    p.ls.run(1.0)
    assert "EKF3 IMU0 is using GPS" in p.texts()  # "EKF3 IMU0 is using GPS" ≈50 s
    for hz in (30.0, 50.0, 100.0):  # "29.9 / 48.6 / 97.2 Hz for 30 / 50 / 100 requested"
        p.request(LPN, hz)
        assert p.rates_hz(2.0)["LOCAL_POSITION_NED"] == pytest.approx(hz, rel=0.05)


def test_ap_warmup_flag_shortens_the_origin():
    p = ap(warmup_s=3.0)
    p.request(LPN, 10.0)
    assert 2.9 <= p.until(lambda: p.first("LOCAL_POSITION_NED") < math.inf, 10.0) <= 3.2
    assert p.result(ARM, 1) == ACCEPTED


def test_ap_streams_are_reset_on_reboot():
    p = ap()
    p.boot()
    assert p.result(246, 1) == ACCEPTED  # PREFLIGHT_REBOOT_SHUTDOWN
    p.ls.run(0.1)
    assert set(p.rates_hz(3.0)) <= {"HEARTBEAT", "TIMESYNC", "STATUSTEXT"}


def test_ap_guided_on_the_ground_ignores_climb_setpoints_then_disarms_itself():
    p = ap()
    p.boot()
    assert p.result(SET_MODE, 1, 4) == ACCEPTED and p.result(ARM, 1) == ACCEPTED
    t_arm = p.ls.t_s
    t_dis = p.until(lambda: not p.ls.v.flight.armed, 15.0, (0.0, 0.0, -0.5))
    assert max(p.ls.fleet.state.pos_ned_m[:, 2]) == 0.0  # never climbed
    assert 9.9 <= t_dis - t_arm <= 10.2  # DISARM_DELAY 10 s
    assert p.texts(t_arm - 0.1)[:1] == ["Arming motors"] and "Disarming motors" in p.texts()


def test_ap_takeoff_disarmed_fails_without_text():
    p = ap()
    p.boot()
    assert p.result(SET_MODE, 1, 4) == ACCEPTED
    t = p.ls.t_s
    assert p.result(TAKEOFF, 0, 0, 0, 0, 0, 0, 2.0) == FAILED
    p.ls.run(0.1)
    assert p.texts(t) == []


def test_ap_disarm_refused_in_the_air_and_until_the_land_detector():
    p = ap()
    p.boot()
    p.request(ESS, 10.0)
    p.airborne(2.0)
    t = p.ls.t_s
    assert p.result(ARM, 0) == FAILED
    accepted_s, on_ground_s, refusals = p.disarm_after_touchdown(every_s=0.1)
    assert 3.1 <= accepted_s <= 3.5 + 0.1 and set(refusals) == {FAILED}  # "3.1–3.5 s"
    assert 3.0 <= on_ground_s <= 3.6  # "ON_GROUND ≈3 s after touchdown" (issue 9: +3.45 s)
    assert [x for x in p.texts(t) if "Disarm" in x] == ["Disarming motors"]  # refusals silent


def test_ap_velocity_step_response():
    p = ap()
    p.boot()
    p.airborne(2.0)
    r = p.step_response()
    # "dead time 0.24 s, t63 0.73 s, t90 1.28 s, peak accel 1.44 m/s², overshoot 0–3 %"
    assert 0.20 <= r["dead_s"] <= 0.28
    assert 0.6 <= r["t63_s"] <= 0.9 and 1.1 <= r["t90_s"] <= 1.45
    assert 1.3 <= r["peak_m_s2"] <= 1.6 and r["overshoot_pct"] <= 3.0
    assert 3.1 <= p.setpoint_timeout_s() <= 3.45  # "GUIDED setpoint timeout 3.27 s"


def test_ap_loiter_without_rc_descends_brake_holds():
    p = ap()
    p.boot()
    p.airborne(3.0)
    assert p.result(SET_MODE, 1, 17) == ACCEPTED  # BRAKE
    z0 = p.ls.pos()[2]
    p.ls.run(8.0)
    assert abs(p.ls.pos()[2] - z0) < 0.1
    assert p.result(SET_MODE, 1, 5) == ACCEPTED  # LOITER, no RC throttle
    speeds = []
    p.until(lambda: speeds.append(p.ls.vel()[2]) or bool(p.ls.fleet.state.on_ground[0]), 10.0)
    assert p.ls.fleet.state.on_ground[0] and max(speeds) == pytest.approx(2.5, abs=0.1)


def test_ap_gps_global_origin_answered_and_each_vehicle_its_own_frame():
    p = Probe("ardupilot", warmup_s=1.0, starts=((0.0, 0.0, 0.0), (14.0, 0.0, 0.0)))
    d_local, d_global = p.two_vehicle_frames()
    assert d_local < 0.05 and d_global == pytest.approx(14.0, abs=0.05)  # "both ≈ (0, 0)"
    ack, origin = p.ls.command(REQUEST, ORIGIN, i=1)
    assert ack.result == ACCEPTED and origin.get_type() == "GPS_GLOBAL_ORIGIN"
    gpi = p.last("GLOBAL_POSITION_INT", 1)
    assert (origin.latitude, origin.longitude) == pytest.approx((gpi.lat, gpi.lon), abs=2)
    p.ls.send(mav.MAVLink_set_gps_global_origin_message(1, 0, 0, 0))  # ignored once set
    ack, again = p.ls.command(REQUEST, ORIGIN)
    assert again.latitude != 0


def test_ap_params_typed_and_set_acknowledged():
    p = ap()
    p.boot()
    values = {m.param_id: m for m in p.ls.send(mav.MAVLink_param_request_list_message(1, 1))}
    assert values["DISARM_DELAY"].param_type == mav.MAV_PARAM_TYPE_INT8
    assert values["DISARM_DELAY"].param_value == 10.0  # C-cast
    assert values["GUID_TIMEOUT"].param_type == mav.MAV_PARAM_TYPE_REAL32
    assert {"FS_GCS_ENABLE", "MAV_SYSID"} <= set(values)
    (pv,) = p.ls.send(mav.MAVLink_param_set_message(1, 1, b"DISARM_DELAY", 5.0, 2))
    assert pv.param_id == "DISARM_DELAY" and pv.param_value == 5.0


# ------------------------------------------------------------------------------------ PX4
@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_px4_startup_timeline(seed):
    p = Probe("px4", seed=seed)
    t_ready = p.until(lambda: any(p.prearm_ok(m) for _, m in p.ls.log[0][-3:]
                                  if m.get_type() == "SYS_STATUS"), 10.0)
    assert p.first("LOCAL_POSITION_NED") == pytest.approx(0.5, abs=0.03)
    assert p.first("HEARTBEAT") == pytest.approx(1.3, abs=0.03)
    assert p.first("GPS_GLOBAL_ORIGIN") == pytest.approx(1.3, abs=0.03)
    assert p.first("HOME_POSITION") == pytest.approx(2.3, abs=0.03)
    assert 5.4 <= t_ready <= 7.5 + 1.0  # SYS_STATUS at 1 Hz
    standby = p.first("HEARTBEAT", lambda m: m.system_status == mav.MAV_STATE_STANDBY)
    assert 4.4 <= standby <= 5.4 + 1.0
    # bench/autopilot_table.py on real PX4 (3 runs): no "Ready for takeoff!" STATUSTEXT, this
    assert p.texts()[:1] == ["Preflight Fail: heading estimate not stable"], p.texts()


def test_px4_seeded_draws_are_deterministic():
    t = [Probe("px4", seed=s).ls.v.estimator.ready_at_s for s in (5, 5, 6)]
    assert t[0] == t[1] != t[2]


def test_px4_default_streams_and_rates():
    p = Probe("px4")
    p.ls.run(8.0)
    rates = p.rates_hz(4.0)
    for kind in ("ATTITUDE", "ATTITUDE_QUATERNION", "ATTITUDE_TARGET", "LOCAL_POSITION_NED",
                 "GLOBAL_POSITION_INT", "POSITION_TARGET_LOCAL_NED"):
        assert rates[kind] == pytest.approx(50.0, rel=0.03), kind
    assert rates["GPS_RAW_INT"] == pytest.approx(5.0, rel=0.1)
    assert rates["VFR_HUD"] == pytest.approx(4.0, rel=0.1)
    for kind in ("HEARTBEAT", "SYS_STATUS", "EXTENDED_SYS_STATE"):
        assert rates[kind] == pytest.approx(1.0, rel=0.3), kind
    assert rates["BATTERY_STATUS"] == pytest.approx(0.5, rel=0.5)
    p.request(LPN, 100.0)
    assert p.rates_hz(1.0)["LOCAL_POSITION_NED"] == pytest.approx(100.0, rel=0.03)


def test_px4_own_origin_per_vehicle_and_ground_z_offset():
    p = Probe("px4", starts=((0.0, 0.0, 0.0), (14.0, 0.0, 0.0)))
    d_local, d_global = p.two_vehicle_frames()
    assert d_local < 0.1 and d_global == pytest.approx(14.0, abs=0.05)
    ack, origin = p.ls.command(REQUEST, ORIGIN)
    assert ack.result == ACCEPTED and origin.get_type() == "GPS_GLOBAL_ORIGIN"
    for i in (0, 1):
        z = [m.z for _, m in p.ls.log[i] if m.get_type() == "LOCAL_POSITION_NED"][-100:]
        assert -0.5 - 0.03 <= sum(z) / len(z) <= -0.15 + 0.03  # "−0.15 to −0.5 m"
        assert 0.003 < float(sum((x - sum(z) / len(z)) ** 2 for x in z) / len(z)) ** 0.5 < 0.05


def test_px4_set_gps_global_origin_used_without_gps():
    from sitl_mock.config import VehicleConfig
    from tests.unit.sitl_lockstep import Lockstep
    ls = Lockstep(VehicleConfig(1, "px4", params=(("SYS_HAS_GPS", 0.0),)))
    ls.run(8.0)
    assert ls.take("LOCAL_POSITION_NED") == [] and ls.v.flight.armable_reason() is not None
    assert ls.take("HEARTBEAT")[-1].system_status == mav.MAV_STATE_UNINIT
    lat, lon = round(ls.v.home_geo.lat_deg * 1e7) + 900, round(ls.v.home_geo.lon_deg * 1e7)
    ls.send(mav.MAVLink_set_gps_global_origin_message(1, lat, lon, 0))
    ls.run(1.5)
    lpn = ls.take("LOCAL_POSITION_NED")[-1]
    assert lpn.x == pytest.approx(-math.radians(900e-7) * 6378137, abs=0.05)  # origin 10 m N
    assert abs(lpn.z) < 0.05  # origin altitude 0: local z is the height (README recipe)
    (_, origin) = ls.command(REQUEST, ORIGIN)
    assert (origin.latitude, origin.longitude, origin.altitude) == (lat, lon, 0)
    assert ls.v.flight.armable_reason() is None


def test_px4_offboard_climbs_from_the_ground_softly():
    p = px4()
    p.boot()
    p.stream(1.5, (0.0, 0.0, -1.0))
    assert p.result(SET_MODE, 129, 6, 0) == ACCEPTED and p.result(ARM, 1) == ACCEPTED
    t_arm = p.ls.t_s
    p.stream(5.0, (0.0, 0.0, -1.0))
    lift = p.first("STATUSTEXT", lambda m: m.text == "Takeoff detected", t_arm)
    assert 1.7 <= lift - t_arm <= 2.3  # "takeoff detected 1.7–2.3 s after arming"
    assert 1.05 <= -p.ls.pos()[2] <= 1.74  # "1.05–1.74 m up 5 s after arming at vz = −1"
    assert "Armed by external command" in p.texts(t_arm - 0.1)


def test_px4_velocity_step_response():
    p = px4()
    p.boot()
    p.airborne(2.0)
    r = p.step_response(repeats=1)
    # "dead time 0.22–0.27 s, t63 0.97–1.37 s, t90 3.4–4.9 s, peak 1.33–1.45 m/s²"
    assert 0.20 <= r["dead_s"] <= 0.29
    assert 0.97 <= r["t63_s"] <= 1.37 and 3.4 <= r["t90_s"] <= 4.9
    assert 1.33 <= r["peak_m_s2"] <= 1.45


@pytest.mark.parametrize(("action", "mode"), [(None, "RTL"), (4, "LAND"), (5, "LOITER")])
def test_px4_offboard_loss_takes_com_obl_rc_act_rtl_by_default(action, mode):
    p = px4()
    p.boot()
    if action is not None:
        p.ls.send(mav.MAVLink_param_set_message(1, 1, b"COM_OBL_RC_ACT",
                                                _int_wire(action), mav.MAV_PARAM_TYPE_INT32))
    p.airborne(2.0)
    p.stream(10.0, (1.0, 0.0, 0.0))  # 10 m from home: RTL climbs first
    t_last = p.ls.t_s - 0.04
    t = p.until(lambda: p.ls.v.flight.mode.name != "OFFBOARD", 5.0)
    assert 1.1 <= t - t_last <= 1.5 and p.ls.v.flight.mode.name == mode
    assert "Failsafe activated" in p.texts(t_last)
    if mode == "RTL":
        p.ls.run(10.0)
        assert -p.ls.pos()[2] > 8.0  # climbs to the return altitude
        assert any(x.startswith("RTL: start return at") for x in p.texts(t_last))


def _int_wire(value: int) -> float:
    from sitl_mock.params import int_to_bytewise
    return int_to_bytewise(value)


def test_px4_disarm_rejected_until_the_land_detector_then_auto_disarm():
    p = px4()
    p.boot()
    p.airborne(2.0)
    accepted_s, on_ground_s, refusals = p.disarm_after_touchdown(every_s=0.3)
    assert 3.8 <= accepted_s <= 6.8 and set(refusals) == {TEMP_REJECTED}
    assert 1.2 <= on_ground_s <= 5.4 + 1.0  # EXTENDED_SYS_STATE at 1 Hz
    assert "Landing detected" in p.texts() and "Disarmed by external command" in p.texts()
    q = px4(seed=7)
    q.boot()
    q.airborne(2.0)
    t_td = q.descend_to_touchdown()
    t_dis = q.until(lambda: not q.ls.v.flight.armed, 12.0, (0.0, 0.0, 0.5))
    t_detect = q.first("STATUSTEXT", lambda m: m.text == "Landing detected", t_td)
    assert t_dis - t_detect == pytest.approx(2.0, abs=0.02)  # COM_DISARM_LAND
    assert 3.4 <= t_dis - t_td <= 7.5 and "Disarmed by landing" in q.texts(t_td)


def test_px4_preflight_auto_disarm_and_hold():
    p = px4()
    p.boot()
    assert p.result(SET_MODE, *PX4_HOLD) == ACCEPTED and p.result(ARM, 1) == ACCEPTED
    t_arm = p.ls.t_s
    t = p.until(lambda: not p.ls.v.flight.armed, 15.0)
    assert 11.2 <= t - t_arm <= 12.2  # "armed on the ground and never took off: 11.2–12.2 s"


def test_px4_params_full_set_int32_bytewise_and_set_acknowledged():
    p = px4()
    p.boot()
    values = {m.param_id: m for m in p.ls.send(mav.MAVLink_param_request_list_message(1, 1))}
    for name in ("COM_OF_LOSS_T", "COM_OBL_RC_ACT", "COM_DISARM_PRFLT", "COM_DISARM_LAND",
                 "MIS_TAKEOFF_ALT", "MAV_SYS_ID", "NAV_DLL_ACT", "COM_RC_IN_MODE",
                 "RTL_RETURN_ALT"):
        assert name in values, name
    sysid = values["MAV_SYS_ID"]
    assert sysid.param_type == mav.MAV_PARAM_TYPE_INT32 and bytewise_to_int(sysid.param_value) == 1
    assert values["COM_OF_LOSS_T"].param_type == mav.MAV_PARAM_TYPE_REAL32
    (pv,) = p.ls.send(mav.MAVLink_param_set_message(1, 1, b"COM_OBL_RC_ACT", _int_wire(5),
                                                    mav.MAV_PARAM_TYPE_INT32))
    assert pv.param_type == mav.MAV_PARAM_TYPE_INT32 and bytewise_to_int(pv.param_value) == 5
    (pv,) = p.ls.send(mav.MAVLink_param_set_message(1, 1, b"COM_OBL_RC_ACT", 4.0,
                                                    mav.MAV_PARAM_TYPE_REAL32))
    assert bytewise_to_int(pv.param_value) == 5  # type mismatch: kept, answered


def test_ap_landed_state_sequence_leg_overshoot_and_land_mode():
    p = ap()
    p.boot()
    t0 = p.ls.t_s - 1.0
    p.airborne(2.0)
    assert p.landed_states(t0)[:3] == [mav.MAV_LANDED_STATE_ON_GROUND,
                                       mav.MAV_LANDED_STATE_TAKEOFF, mav.MAV_LANDED_STATE_IN_AIR]
    assert 0.6 <= p.waypoint_overshoot_m() <= 0.8  # "waypoint overshoot on a 13 m leg: 0.6–0.8 m"
    _, on_ground_s, disarm_s = p.nav_land()
    assert 2.0 <= disarm_s <= 2.3  # "LAND ... auto-disarm 2.1 s after touchdown"
    assert on_ground_s <= disarm_s + 0.2


def test_px4_nav_land_hold_and_arming_without_rc():
    p = px4()
    p.boot()
    assert p.result(SET_MODE, 129, 3, 0) == ACCEPTED  # POSCTL
    assert p.result(ARM, 1) == TEMP_REJECTED  # "POSCTL is refused (TEMPORARILY_REJECTED, ...)"
    p.ls.run(0.05)
    assert any(x.startswith("Arming denied: Resolve system health") for x in p.texts())
    p.airborne(2.0)
    assert p.result(SET_MODE, *PX4_HOLD) == ACCEPTED
    z = []
    p.until(lambda: z.append(-p.ls.pos()[2]) and False, 20.0)
    assert 1.73 <= min(z) and max(z) <= 2.14  # "Hold ... altitude 1.73–2.14 m"
    assert p.result(SET_MODE, 129, 6, 0) == TEMP_REJECTED  # no setpoints: no OFFBOARD
    t0 = p.ls.t_s
    touchdown_s, on_ground_s, disarm_s = p.nav_land()
    assert 4.3 <= touchdown_s <= 4.9  # "touchdown 4.3–4.75 s after the command"
    assert 5.4 <= on_ground_s <= 5.5 + 1.0  # "ON_GROUND 5.4 s after true touchdown"
    assert 7.4 <= disarm_s <= 7.5 + 0.02  # "auto-disarm 7.4–7.5 s after touchdown"
    assert p.landed_states(t0)[-2:] == [mav.MAV_LANDED_STATE_LANDING,
                                        mav.MAV_LANDED_STATE_ON_GROUND]


def test_px4_takeoff_ramp_starts_at_the_climb_demand_not_at_arming():
    p = px4()
    p.boot()
    p.stream(1.5, (0.0, 0.0, 0.0))
    assert p.result(SET_MODE, 129, 6, 0) == ACCEPTED and p.result(ARM, 1) == ACCEPTED
    p.stream(5.0, (0.0, 0.0, 0.0))  # spooled up, no climb asked
    assert p.ls.fleet.state.on_ground[0]
    p.stream(1.0, (0.0, 0.0, -1.0))
    assert -p.ls.pos()[2] < 0.2  # still the soft ramp
    p.stream(4.0, (0.0, 0.0, -1.0))
    assert 1.05 <= -p.ls.pos()[2] <= 3.5


def test_realistic_vehicles_survive_every_command_and_garbage():
    """Every command id the mock knows, with odd parameters, and random bytes: no handler
    error, still answering (the realistic paths: reboot, origin, typed PARAM_SET, ...)."""
    import numpy as np

    from sitl_mock.config import VehicleConfig
    from tests.unit.sitl_lockstep import Lockstep
    ls = Lockstep(VehicleConfig(1, "px4"), VehicleConfig(2, "ardupilot", ekf_warmup_s=0.5))
    ls.run(8.0)
    rng = np.random.default_rng(1)
    commands = (ARM, TAKEOFF, 21, 20, 17, SET_MODE, 511, 510, REQUEST, 520, 246, 12345)
    odd = (math.nan, math.inf, -1.0, 0.0, 1.0, 21196.0, 1e9)
    for k in range(600):
        i = k % 2
        params = [float(rng.choice(odd)) for _ in range(7)]
        ls.command(commands[k % len(commands)], *params, i=i)
        ls.send(mav.MAVLink_set_gps_global_origin_message(i + 1, int(rng.integers(-9e8, 9e8)),
                                                          int(rng.integers(-18e8, 18e8)),
                                                          int(rng.integers(-1e6, 1e6))), i)
        ls.send(mav.MAVLink_param_set_message(i + 1, 1, b"COM_OBL_RC_ACT" if i == 0
                                              else b"DISARM_DELAY", float(rng.choice(odd)),
                                              int(rng.integers(1, 11))), i)
        ls.send_bytes(rng.integers(0, 256, 40, dtype=np.uint8).tobytes(), i)
        if k % 10 == 0:
            ls.step()
    for v in ls.vehicles:
        assert v.stats.handler_errors == 0
    ls.run(8.0)
    assert ls.command(520, 1)[0].result == ACCEPTED


def test_ap_home_position_comes_with_a_shortened_origin():
    p = ap(warmup_s=2.0)
    p.ls.run(2.5)
    ack, home = p.ls.command(REQUEST, mav.MAVLINK_MSG_ID_HOME_POSITION)
    assert ack.result == ACCEPTED and home.get_type() == "HOME_POSITION"
    assert (home.x, home.y) == (0.0, 0.0)  # its own frame: home is where it booted


def test_px4_nav_land_gcs_disarm_accepted_at_maybe_landed_before_on_ground():
    # bench/autopilot_table.py on real PX4: a GCS disarm tried every 0.3 s from touchdown was
    # accepted 6.4-7.1 s after NAV_LAND from 2 m (touchdown 4.3-4.75 s), before ON_GROUND
    p = px4()
    p.boot()
    p.airborne(2.0)
    assert p.result(LAND) == ACCEPTED
    t_td = p.until(lambda: bool(p.ls.fleet.state.on_ground[0]), 30.0)
    answers = []
    while p.ls.v.flight.armed and p.ls.t_s - t_td < 10.0:
        answers.append((p.ls.t_s - t_td, p.result(ARM, 0)))
        p.ls.run(0.3)
    accepted = [t for t, r in answers if r == ACCEPTED]
    assert accepted and 1.8 <= accepted[0] <= 2.5 + 0.35, answers
    assert {r for t, r in answers if t < 1.8} == {TEMP_REJECTED}
    p.ls.run(1.1)  # ON_GROUND follows the disarm (real: 0.1-0.4 s later)
    assert p.landed_states(t_td)[-1] == mav.MAV_LANDED_STATE_ON_GROUND
