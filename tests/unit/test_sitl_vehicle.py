"""sitl_mock.vehicle / flight / telemetry: pure, fake time, bytes through the real codec."""

from __future__ import annotations

import functools
import math

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mav

from sitl_mock.config import SensorFault, VehicleConfig
from tests.unit.sitl_lockstep import NAN, Lockstep

IdealConfig = functools.partial(VehicleConfig, ideal=True)
"""These tests pin the --ideal (instant) vehicle; test_sitl_realism.py the realistic one."""

ACCEPTED, TEMP_REJECTED, FAILED, UNSUPPORTED = 0, 1, 4, 3
ARM, TAKEOFF, LAND, SET_MODE = 400, 22, 21, 176
PX4_LOITER, PX4_OFFBOARD, PX4_LAND = 50593792, 393216, 100925440

# COMMAND_LONG(target 1/1, ARM, p1=1) from 245/190, seq 0, as MAVSDK/pymavlink put it on the wire.
ARM_FRAME = bytes.fromhex("fd20000000f5be4c00000000803f" + "00" * 24 + "900101010a6d")


def px4(**kw) -> Lockstep:
    return Lockstep(IdealConfig(1, "px4", **kw))


def ardu(**kw) -> Lockstep:
    return Lockstep(IdealConfig(1, "ardupilot", **kw))


def heartbeat(ls: Lockstep, seconds: float = 1.0):
    ls.take("HEARTBEAT")
    ls.run(seconds)
    return ls.take("HEARTBEAT")[-1]


def stream(ls: Lockstep, vn: float, ve: float = 0.0, vd: float = 0.0):
    return lambda: ls.velocity(vn, ve, vd)


# ----------------------------------------------------------------------------- identity
def test_px4_heartbeat_identity_and_armed_bits():
    ls = px4()
    hb = heartbeat(ls)
    assert (hb.type, hb.autopilot, hb.mavlink_version) == (2, 12, 3)
    assert hb.base_mode & 0x01 and not hb.base_mode & 0x80
    assert (hb.custom_mode, hb.system_status) == (PX4_LOITER, 3)
    assert ls.result(ARM, 1) == ACCEPTED
    hb = heartbeat(ls)
    assert hb.base_mode & 0x81 == 0x81 and hb.system_status == 4


def test_ardupilot_heartbeat_identity():
    hb = heartbeat(ardu())
    assert (hb.type, hb.autopilot, hb.custom_mode) == (2, 3, 0)  # STABILIZE
    assert hb.base_mode & 0x01


def test_heartbeat_byte_literal():
    ls = px4()
    ls.run(0.01)
    hb = ls.take("HEARTBEAT")[0]
    # custom_mode AUTO.LOITER, type 2, autopilot 12, base_mode 0x1D (custom | auto flags), STANDBY
    assert hb.pack(mav.MAVLink(None, 1, 1)) == bytes.fromhex("fd09000000010100000000000403020c"
                                                             "1d03032dc7")


def test_arm_frame_byte_literal_is_acked_to_sender():
    ls = px4()
    (ack,) = ls.send_bytes(ARM_FRAME)
    assert ack.get_type() == "COMMAND_ACK"
    assert (ack.command, ack.result, ack.target_system, ack.target_component) == (400, 0, 245, 190)
    assert ls.v.flight.armed


def test_truncated_and_corrupted_frames_are_counted_not_raised():
    ls = px4()
    assert ls.send_bytes(ARM_FRAME[:-3]) == []
    bad_crc = ARM_FRAME[:-1] + bytes([ARM_FRAME[-1] ^ 0xFF])
    assert ls.send_bytes(bad_crc) == []
    assert ls.send_bytes(b"\x00garbage\xfd\x01") == []
    stats = ls.codecs[0].stats
    assert stats.bad_datagrams == 3 and not ls.v.flight.armed
    assert len(ls.send_bytes(ARM_FRAME)) == 1  # the parser recovered


# ------------------------------------------------------------------------------ routing
def test_messages_for_other_systems_are_dropped():
    ls = px4()
    assert ls.command(ARM, 1, target=2) == []
    assert ls.v.stats.foreign == 1 and not ls.v.flight.armed
    assert ls.command(ARM, 1, target=0)[0].result == ACCEPTED  # broadcast accepted


@pytest.mark.parametrize(("component", "accepted"), [(0, True), (1, True), (5, False)])
def test_target_component_0_or_1(component, accepted):
    ls = px4()
    replies = ls.send(mav.MAVLink_command_long_message(1, component, ARM, 0, 1, *[NAN] * 6))
    assert bool(replies) is accepted
    assert ls.v.stats.bad_component == (0 if accepted else 1)


# -------------------------------------------------------------------------------- modes
def test_px4_offboard_needs_setpoints_first():
    ls = px4()
    ls.airborne(2.0)
    assert ls.result(SET_MODE, 129, 6, 0) == TEMP_REJECTED
    ls.run(0.5, stream(ls, 0.0))
    assert ls.result(SET_MODE, 129, 6, 0) == ACCEPTED
    assert heartbeat(ls, 0.2).custom_mode == PX4_OFFBOARD or ls.v.flight.mode.name == "OFFBOARD"


def test_px4_takeoff_goes_to_hold_at_mis_takeoff_alt():
    ls = px4(params=(("MIS_TAKEOFF_ALT", 1.5),))
    assert ls.result(ARM, 1) == ACCEPTED
    assert ls.result(TAKEOFF) == ACCEPTED  # all NaN: MIS_TAKEOFF_ALT
    ls.run(0.3)
    assert ls.take("EXTENDED_SYS_STATE")[-1].landed_state == 3  # TAKEOFF
    ls.run(4.0)
    assert ls.v.flight.mode.name == "LOITER" and abs(ls.pos()[2] + 1.5) < 0.1
    assert ls.take("EXTENDED_SYS_STATE")[-1].landed_state == 2  # IN_AIR


def test_ardupilot_takeoff_needs_guided_and_armed():
    ls = ardu()
    assert ls.result(TAKEOFF, 0, 0, 0, 0, 0, 0, 2.0) == FAILED  # disarmed, STABILIZE
    assert ls.result(ARM, 1) == ACCEPTED
    assert ls.result(TAKEOFF, 0, 0, 0, 0, 0, 0, 2.0) == FAILED  # armed, but not GUIDED
    assert ls.result(SET_MODE, 1, 4) == ACCEPTED
    assert ls.result(TAKEOFF, 0, 0, 0, 0, 0, 0, 2.0) == ACCEPTED
    ls.run(5.0)
    assert ls.v.flight.mode.name == "GUIDED" and abs(ls.pos()[2] + 2.0) < 0.1
    assert ls.result(TAKEOFF, 0, 0, 0, 0, 0, 0, 2.0) == FAILED  # already flying


def test_ardupilot_unknown_mode_failed_and_statustext():
    ls = ardu()
    assert ls.result(SET_MODE, 1, 99) == FAILED
    ls.run(0.02)
    assert ls.take("STATUSTEXT")


def test_disarm_in_air_refused_unless_forced():
    ls = px4()
    ls.airborne(2.0)
    assert ls.result(ARM, 0) == TEMP_REJECTED
    assert ls.result(ARM, 0, 21196) == ACCEPTED
    ls.run(1.0)
    assert ls.pos()[2] > -2.0 + 1.0  # falls


def test_land_then_auto_disarm_after_com_disarm_land():
    ls = px4()
    ls.airborne(1.0)
    assert ls.result(LAND) == ACCEPTED
    ls.run(1.0 / 0.7 + 0.5)
    assert ls.v.flight.on_ground and ls.v.flight.armed
    ls.run(2.1)
    assert not ls.v.flight.armed and ls.v.flight.stats.auto_disarms == 1


def test_px4_preflight_auto_disarm():
    ls = px4()
    assert ls.result(ARM, 1) == ACCEPTED
    ls.run(9.9)
    assert ls.v.flight.armed
    ls.run(0.2)
    assert not ls.v.flight.armed


# ------------------------------------------------------------------------- setpoints
@pytest.mark.parametrize("flavour", ["px4", "ardupilot"])
def test_velocity_setpoint_is_followed(flavour):
    ls = Lockstep(IdealConfig(1, flavour))
    ls.airborne(2.0)
    ls.run(0.5, stream(ls, 1.0, -0.5))
    mode = (129, 6, 0) if flavour == "px4" else (1, 4)
    assert ls.result(SET_MODE, *mode) == ACCEPTED
    start = ls.pos()
    ls.run(3.0, stream(ls, 1.0, -0.5))
    assert ls.vel()[:2] == pytest.approx([1.0, -0.5], abs=0.02)
    moved = ls.pos() - start
    assert moved[0] == pytest.approx(2.75, abs=0.3) and moved[1] == pytest.approx(-1.37, abs=0.2)
    assert abs(moved[2]) < 0.05


def test_body_frame_velocity_rotates_with_heading():
    ls = px4()
    ls.airborne(2.0)
    east = math.pi / 2
    ls.run(0.5, lambda: ls.velocity(0, 0, 0, yaw=east))
    assert ls.result(SET_MODE, 129, 6, 0) == ACCEPTED
    ls.run(3.0, lambda: ls.velocity(0, 0, 0, yaw=east))
    assert ls.v.flight.yaw_rad == pytest.approx(east, abs=0.01)
    # MAVSDK set_velocity_body: frame 8, mask 0x05C7; forward 1 m/s while facing east
    ls.run(3.0, lambda: ls.velocity(1.0, 0, 0, frame=8, mask=0x05C7))
    assert ls.vel() == pytest.approx([0.0, 1.0, 0.0], abs=0.03)


def test_local_offset_ned_is_ned_for_velocity():
    ls = px4()
    ls.airborne(2.0)
    ls.run(0.5, lambda: ls.velocity(0, 1.0, 0, frame=7))
    assert ls.result(SET_MODE, 129, 6, 0) == ACCEPTED
    ls.run(2.0, lambda: ls.velocity(0, 1.0, 0, frame=7))
    assert ls.vel() == pytest.approx([0.0, 1.0, 0.0], abs=0.03)


def test_acceleration_setpoint():
    ls = px4()
    ls.airborne(2.0)
    accel = 0x0C38  # ignore position, velocity, yaw, yaw rate: use afx, afy, afz
    send = lambda: ls.send(mav.MAVLink_set_position_target_local_ned_message(  # noqa: E731
        0, 1, 1, 1, accel, 0, 0, 0, 0, 0, 0, 0.5, 0, 0, 0, 0))
    ls.run(0.5, send)
    assert ls.result(SET_MODE, 129, 6, 0) == ACCEPTED
    ls.run(2.0, send)
    assert ls.vel()[0] == pytest.approx(0.5 * 2.0, abs=0.2)


def test_position_only_and_bad_frame_setpoints_are_counted_and_ignored():
    ls = px4()
    pos_only = 0x0DF8
    ls.send(mav.MAVLink_set_position_target_local_ned_message(0, 1, 1, 1, pos_only, 5, 5, -2,
                                                              0, 0, 0, 0, 0, 0, 0, 0))
    ls.velocity(1, 0, 0, frame=mav.MAV_FRAME_LOCAL_ENU)
    assert ls.v.stats.setpoints_ignored == 1 and ls.v.stats.setpoints_bad_frame == 1
    assert ls.v.flight.stats.setpoints == 0


# ------------------------------------------------------------------------- failsafes
def test_px4_offboard_loss_holds_within_com_of_loss_t():
    ls = px4()
    ls.airborne(2.0)
    ls.run(0.5, stream(ls, 1.0))
    assert ls.result(SET_MODE, 129, 6, 0) == ACCEPTED
    ls.run(2.0, stream(ls, 1.0))
    last = ls.t_s
    ls.run(0.95)
    assert ls.v.flight.mode.name == "OFFBOARD"
    ls.run(0.1)
    assert ls.v.flight.mode.name == "LOITER" and ls.v.flight.stats.offboard_losses == 1
    assert ls.t_s - last <= 1.05 + 1e-9
    ls.run(4.0)
    assert abs(ls.vel()[0]) < 0.05  # holds position


def test_ardupilot_guided_timeout_stops_but_stays_guided():
    ls = ardu()
    ls.airborne(2.0)
    ls.run(1.0, stream(ls, 1.0))
    ls.run(2.9)
    assert ls.v.flight.mode.name == "GUIDED" and ls.vel()[0] == pytest.approx(1.0, abs=0.02)
    ls.run(4.0)
    assert ls.v.flight.mode.name == "GUIDED" and abs(ls.vel()[0]) < 0.05
    assert ls.v.flight.stats.guided_timeouts == 1
    ls.run(1.0, stream(ls, 0.0, 1.0))  # new targets resume
    assert ls.vel()[1] > 0.5


def test_guid_timeout_parameter_is_live():
    ls = ardu()
    ls.airborne(2.0)
    (pv,) = ls.send(mav.MAVLink_param_set_message(1, 1, b"GUID_TIMEOUT", 0.5, 9))
    assert pv.param_value == 0.5
    ls.run(1.0, stream(ls, 1.0))
    ls.run(0.6)
    assert ls.v.flight.stats.guided_timeouts == 1


def test_battery_failsafe_lands_and_disarms():
    ls = px4(params=(("BAT1_CAPACITY", 50.0),))
    ls.airborne(1.0)
    ls.run(12.0)
    f = ls.v.flight
    assert f.stats.battery_failsafes == 1 and not f.armed
    texts = [m.text for m in ls.take("STATUSTEXT")]
    assert any("battery" in t.lower() for t in texts)
    assert ls.result(ARM, 1) == TEMP_REJECTED


def test_sensor_fault_lands_disarms_and_blocks_arming():
    ls = ardu(sensor_fault=SensorFault("gps", at_s=4.5), params=(("DISARM_DELAY", 1.0),))
    ls.airborne(1.0)
    ls.run(1.5)
    assert ls.v.flight.mode.name == "LAND" and ls.v.flight.failsafe == "health"
    assert ls.result(SET_MODE, 1, 4) == FAILED  # cannot leave the failsafe
    ls.run(4.0)
    assert not ls.v.flight.armed and ls.v.flight.on_ground
    status = ls.take("SYS_STATUS")[-1]
    assert not status.onboard_control_sensors_health & mav.MAV_SYS_STATUS_SENSOR_GPS
    assert not status.onboard_control_sensors_health & mav.MAV_SYS_STATUS_PREARM_CHECK
    assert status.onboard_control_sensors_present & mav.MAV_SYS_STATUS_GEOFENCE
    assert ls.result(ARM, 1) == FAILED


# ------------------------------------------------------------------------- telemetry
def test_set_message_interval_rates():
    ls = px4()
    lpn = mav.MAVLINK_MSG_ID_LOCAL_POSITION_NED
    ls.run(1.0)
    assert len(ls.take("LOCAL_POSITION_NED")) == pytest.approx(30, abs=1)
    assert ls.result(511, lpn, 20000) == ACCEPTED
    ls.run(1.0)
    assert len(ls.take("LOCAL_POSITION_NED")) == pytest.approx(50, abs=1)
    assert ls.result(511, lpn, 1000) == ACCEPTED  # 1 kHz asked: capped at 100 Hz
    ls.run(1.0)
    assert len(ls.take("LOCAL_POSITION_NED")) == pytest.approx(100, abs=1)
    assert ls.result(511, lpn, -1) == ACCEPTED
    ls.run(0.5)
    assert ls.take("LOCAL_POSITION_NED") == []
    assert ls.result(511, 9999, 1000) == UNSUPPORTED


def test_request_message_and_capabilities():
    ls = px4()
    ack, version = ls.command(512, mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
    assert ack.result == ACCEPTED and version.get_type() == "AUTOPILOT_VERSION"
    assert version.capabilities & mav.MAV_PROTOCOL_CAPABILITY_MAVLINK2
    ack, home = ls.command(512, mav.MAVLINK_MSG_ID_HOME_POSITION)
    assert home.get_type() == "HOME_POSITION"
    assert ls.command(512, 12345)[0].result == UNSUPPORTED
    assert ls.command(520, 1)[1].get_type() == "AUTOPILOT_VERSION"


def test_global_position_is_flat_earth_from_home():
    ls = px4()
    ls.airborne(2.0)
    ls.run(0.5, stream(ls, 0.0))
    ls.result(SET_MODE, 129, 6, 0)
    ls.run(12.0, stream(ls, 1.0))
    ls.take("GLOBAL_POSITION_INT")
    ls.run(0.2, stream(ls, 1.0))
    gpi = ls.take("GLOBAL_POSITION_INT")[-1]
    home = ls.v.home_geo
    north = ls.pos()[0]
    assert (gpi.lat / 1e7 - home.lat_deg) * math.pi / 180 * 6378137 == pytest.approx(north,
                                                                                    abs=0.15)
    assert gpi.relative_alt == pytest.approx(2000, abs=60)
    assert gpi.alt == pytest.approx((home.alt_amsl_m + 2.0) * 1000, abs=60)
    assert gpi.vx == pytest.approx(100, abs=3)


@pytest.mark.parametrize(("bug", "expected"), [("negate", [-1, 0, 0]), ("swap-xy", [0, 1, 0]),
                                               ("zero", [0, 0, 0])])
def test_velocity_bug_corrupts_reports_not_physics(bug, expected):
    ls = px4(velocity_bug=bug)
    ls.airborne(2.0)
    ls.run(0.5, stream(ls, 1.0))
    ls.result(SET_MODE, 129, 6, 0)
    ls.run(3.0, stream(ls, 1.0))
    lpn = ls.take("LOCAL_POSITION_NED")[-1]
    assert [lpn.vx, lpn.vy, lpn.vz] == pytest.approx(expected, abs=0.03)
    assert ls.vel()[0] == pytest.approx(1.0, abs=0.02)  # truth untouched
    assert lpn.x == pytest.approx(ls.pos()[0], abs=0.05)


def test_heading_error_turns_the_estimate_and_the_flight_not_the_position():
    # the estimator's heading 35 deg counter-clockwise of the truth: the vehicle flies its
    # estimate's 1 m/s north, which is truly 35 deg east of north, and reports that north
    ls = px4(heading_error_deg=-35.0)
    ls.airborne(2.0)
    ls.run(0.5, stream(ls, 1.0))
    ls.result(SET_MODE, 129, 6, 0)
    ls.run(12.0, stream(ls, 1.0))
    lpn = ls.take("LOCAL_POSITION_NED")[-1]
    turned = [math.cos(math.radians(35.0)), math.sin(math.radians(35.0))]
    assert ls.vel()[:2] == pytest.approx(turned, abs=0.03)
    assert [lpn.vx, lpn.vy] == pytest.approx([1.0, 0.0], abs=0.03)
    assert [lpn.x, lpn.y] == pytest.approx(ls.pos()[:2], abs=0.05)
    gpi = ls.take("GLOBAL_POSITION_INT")[-1]
    assert [gpi.vx, gpi.vy] == pytest.approx([100, 0], abs=3)


def test_params_list_read_set():
    ls = px4()
    values = ls.send(mav.MAVLink_param_request_list_message(1, 1))
    names = {m.param_id for m in values}
    assert {"COM_OF_LOSS_T", "COM_DISARM_LAND", "BAT1_CAPACITY", "MIS_TAKEOFF_ALT"} <= names
    assert all(m.param_count == len(values) and m.param_type == 9 for m in values)
    (by_name,) = ls.send(mav.MAVLink_param_request_read_message(1, 1, b"COM_OF_LOSS_T", -1))
    assert by_name.param_value == 1.0
    (by_index,) = ls.send(mav.MAVLink_param_request_read_message(1, 1, b"", by_name.param_index))
    assert by_index.param_id == "COM_OF_LOSS_T"
    assert ls.send(mav.MAVLink_param_set_message(1, 1, b"NO_SUCH", 1.0, 9)) == []
    assert ls.v.stats.param_unknown == 1


def test_ping_and_timesync_answered():
    ls = px4()
    (pong,) = ls.send(mav.MAVLink_ping_message(123, 7, 0, 0))
    assert (pong.time_usec, pong.seq, pong.target_system, pong.target_component) == \
        (123, 7, 245, 190)
    (ts,) = ls.send(mav.MAVLink_timesync_message(0, 555))
    assert ts.ts1 == 555


def test_mode_change_sends_heartbeat_at_once():
    ls = px4()
    ls.run(1.5)
    ls.take("HEARTBEAT")
    ls.result(LAND)
    ls.run(0.02)
    (hb,) = ls.take("HEARTBEAT")
    assert hb.custom_mode == PX4_LAND


# ---------------------------------------------------------------------------- signing
KEY = bytes(range(32))


def _signed(msg, key: bytes, link_id: int = 1):
    gcs = mav.MAVLink(None, 245, 190)
    gcs.signing.secret_key, gcs.signing.sign_outgoing = key, True
    gcs.signing.link_id, gcs.signing.timestamp = link_id, 1000
    return msg.pack(gcs)


def test_signing_refuses_unsigned_and_wrongly_signed():
    ls = Lockstep(IdealConfig(1, "px4"), signing_key=KEY)
    arm = mav.MAVLink_command_long_message(1, 1, ARM, 0, 1, *[NAN] * 6)
    assert ls.send_bytes(ARM_FRAME) == []  # unsigned
    assert ls.send_bytes(_signed(arm, bytes(32))) == []  # wrong key
    stats = ls.codecs[0].stats
    assert (stats.signing_refused, stats.bad_signature) == (2, 1)
    assert not ls.v.flight.armed
    (ack,) = ls.send_bytes(_signed(arm, KEY))
    assert ack.result == ACCEPTED and ls.v.flight.armed
    assert ls.send_bytes(_signed(arm, KEY)) == []  # replayed timestamp
    assert ls.codecs[0].encode([ack])[2] & 0x01  # replies are signed too


# ------------------------------------------------------------------------------- fuzz
def test_fuzz_random_and_truncated_frames_never_crash():
    rng = np.random.default_rng(42)
    ls = Lockstep(IdealConfig(1, "px4"), IdealConfig(2, "ardupilot"))
    good = [ARM_FRAME, mav.MAVLink_set_position_target_local_ned_message(
        0, 1, 1, 1, 0x09C7, 0, 0, 0, 1, 0, 0, 0, 0, 0, 0, 0).pack(mav.MAVLink(None, 245, 190))]
    for k in range(3000):
        kind = k % 3
        if kind == 0:
            data = rng.integers(0, 256, int(rng.integers(0, 300)), dtype=np.uint8).tobytes()
        elif kind == 1:
            frame = good[k % 2]
            data = frame[: int(rng.integers(0, len(frame)))]
        else:  # a valid frame with random bytes flipped
            frame = bytearray(good[k % 2])
            for j in rng.integers(0, len(frame), 2):
                frame[j] ^= int(rng.integers(1, 256))
            data = bytes(frame)
        for i in (0, 1):
            ls.send_bytes(data, i)
        if k % 100 == 0:
            ls.step()
    for i in (0, 1):
        assert ls.codecs[i].stats.bad_datagrams > 1500
        assert ls.vehicles[i].stats.handler_errors == 0
    assert ls.result(ARM, 0) == ACCEPTED  # still alive and answering
