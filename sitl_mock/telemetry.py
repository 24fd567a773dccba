"""Telemetry of one vehicle: message builders (SI -> MAVLink wire units) and the rate scheduler.

Pure: builders take the vehicle's state and ``t_s``; :class:`Streams` decides what is due.
The reported velocity can be corrupted (the 'self-velocity bug') without touching the physics.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import TYPE_CHECKING

from pymavlink.dialects.v20 import common as mav

if TYPE_CHECKING:
    from sitl_mock.vehicle import Vehicle

EARTH_RADIUS_M = 6378137.0
MAX_RATE_HZ = 100.0
S = mav  # short alias for the enum constants below

SENSOR_BITS = {"gyro": S.MAV_SYS_STATUS_SENSOR_3D_GYRO, "accel": S.MAV_SYS_STATUS_SENSOR_3D_ACCEL,
               "mag": S.MAV_SYS_STATUS_SENSOR_3D_MAG,
               "baro": S.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE,
               "gps": S.MAV_SYS_STATUS_SENSOR_GPS}
SENSORS_PRESENT = (sum(SENSOR_BITS.values()) | S.MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL
                   | S.MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION
                   | S.MAV_SYS_STATUS_SENSOR_YAW_POSITION
                   | S.MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL
                   | S.MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL
                   | S.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS | S.MAV_SYS_STATUS_GEOFENCE
                   | S.MAV_SYS_STATUS_AHRS | S.MAV_SYS_STATUS_SENSOR_BATTERY
                   | S.MAV_SYS_STATUS_PREARM_CHECK)
CAPABILITIES = (S.MAV_PROTOCOL_CAPABILITY_MAVLINK2 | S.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
                | S.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
                | S.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED)


def turn_ne(vec: list[float], angle_rad: float) -> list[float]:
    """A NED vector's horizontal part turned by ``angle_rad`` (north towards east); down as is.
    With one horizontal axis NaN (a setpoint's masked axis) it is returned as it is."""
    n, e, d = vec
    if not (math.isfinite(n) and math.isfinite(e)):
        return list(vec)
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    return [c * n - s * e, s * n + c * e, d]


def reported_velocity(v: Vehicle) -> list[float]:
    """What the vehicle's estimator reports [m/s; NED]: its true velocity as its heading error
    turns it, then corrupted by its velocity bug."""
    vel = v.flight.vel
    if v.heading_error_rad:
        vel = turn_ne(vel, v.heading_error_rad)
    return corrupt_velocity(vel, v.velocity_bug)


def corrupt_velocity(vel: list[float], bug: str | None) -> list[float]:
    """The velocity a buggy estimator would report [m/s; NED] (config.VELOCITY_BUGS)."""
    if bug is None:
        return vel
    n, e, d = vel
    if bug == "negate":
        return [-n, -e, -d]
    if bug == "negate-xy":
        return [-n, -e, d]
    if bug == "swap-xy":
        return [e, n, d]
    return [0.0, 0.0, 0.0]  # "zero"


def ned_to_geodetic(home_lat_deg: float, home_lon_deg: float, home_alt_amsl_m: float,
                    pos_ned_m: list[float]) -> tuple[int, int, int]:
    """Flat-earth (lat degE7, lon degE7, alt AMSL mm) of a local NED position."""
    lat = home_lat_deg + math.degrees(pos_ned_m[0] / EARTH_RADIUS_M)
    lon = home_lon_deg + math.degrees(
        pos_ned_m[1] / (EARTH_RADIUS_M * math.cos(math.radians(home_lat_deg))))
    return round(lat * 1e7), round(lon * 1e7), round((home_alt_amsl_m - pos_ned_m[2]) * 1000)


def _i16(x: float) -> int:
    return max(-32768, min(32767, round(x)))


def heartbeat(v: Vehicle, t_s: float) -> mav.MAVLink_message:
    f = v.flight
    base = S.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | f.mode.base_flags
    if f.armed:
        base |= S.MAV_MODE_FLAG_SAFETY_ARMED
    status = S.MAV_STATE_ACTIVE if f.armed else S.MAV_STATE_STANDBY
    if f.armed and f.failsafe:
        status = S.MAV_STATE_CRITICAL
    if not f.armed and v.uninit(t_s):
        status = S.MAV_STATE_UNINIT
    return mav.MAVLink_heartbeat_message(S.MAV_TYPE_QUADROTOR, v.flavour.autopilot, base,
                                         f.mode.custom_mode, status, 3)


def sys_status(v: Vehicle, t_s: float) -> mav.MAVLink_message:
    f = v.flight
    health = SENSORS_PRESENT
    for sensor in f.faults:
        health &= ~SENSOR_BITS[sensor]
    if f.armable_reason() is not None and not f.armed:
        health &= ~S.MAV_SYS_STATUS_PREARM_CHECK
    b = f.battery
    return mav.MAVLink_sys_status_message(
        SENSORS_PRESENT, SENSORS_PRESENT, health, 200, min(65535, round(b.voltage_v * 1000)),
        _i16(b.current_a * 100), round(100 * b.remaining), 0, 0, 0, 0, 0, 0)


def extended_sys_state(v: Vehicle, t_s: float) -> mav.MAVLink_message:
    return mav.MAVLink_extended_sys_state_message(S.MAV_VTOL_STATE_UNDEFINED,
                                                  v.flight.landed_state())


def geodetic_to_ned(home_lat_deg: float, home_lon_deg: float, home_alt_amsl_m: float,
                    lat_deg: float, lon_deg: float, alt_amsl_m: float) -> list[float]:
    """Inverse of :func:`ned_to_geodetic` [m; NED from home]."""
    north = math.radians(lat_deg - home_lat_deg) * EARTH_RADIUS_M
    east = math.radians(lon_deg - home_lon_deg) * EARTH_RADIUS_M * math.cos(
        math.radians(home_lat_deg))
    return [north, east, home_alt_amsl_m - alt_amsl_m]


def local_position_ned(v: Vehicle, t_s: float) -> mav.MAVLink_message:
    p = v.local_ned(v.flight.pos, noisy=True)
    vn, ve, vd = reported_velocity(v)
    return mav.MAVLink_local_position_ned_message(v.boot_ms(t_s), p[0], p[1], p[2], vn, ve, vd)


def attitude(v: Vehicle, t_s: float) -> mav.MAVLink_message:
    return mav.MAVLink_attitude_message(v.boot_ms(t_s), v.roll_rad, v.pitch_rad, v.flight.yaw_rad,
                                        0.0, 0.0, v.yaw_rate_rad_s)


def _quaternion(roll: float, pitch: float, yaw: float) -> list[float]:
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return [cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy]


def attitude_quaternion(v: Vehicle, t_s: float) -> mav.MAVLink_message:
    q = _quaternion(v.roll_rad, v.pitch_rad, v.flight.yaw_rad)
    return mav.MAVLink_attitude_quaternion_message(v.boot_ms(t_s), *q, 0.0, 0.0,
                                                   v.yaw_rate_rad_s)


def global_position_int(v: Vehicle, t_s: float) -> mav.MAVLink_message:
    f, h = v.flight, v.home_geo
    lat, lon, alt = ned_to_geodetic(h.lat_deg, h.lon_deg, h.alt_amsl_m, f.pos)
    vn, ve, vd = reported_velocity(v)
    hdg = round(math.degrees(f.yaw_rad) * 100) % 36000
    return mav.MAVLink_global_position_int_message(
        v.boot_ms(t_s), lat, lon, alt, round((f.home_ned[2] - f.pos[2]) * 1000),
        _i16(vn * 100), _i16(ve * 100), _i16(vd * 100), hdg)


def home_position(v: Vehicle, t_s: float) -> mav.MAVLink_message:
    h, home = v.home_geo, v.flight.home_ned
    lat, lon, alt = ned_to_geodetic(h.lat_deg, h.lon_deg, h.alt_amsl_m, home)
    x, y, z = v.local_ned(home)
    return mav.MAVLink_home_position_message(lat, lon, alt, x, y, z,
                                             [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0,
                                             int(t_s * 1e6))


def gps_global_origin(v: Vehicle, t_s: float) -> mav.MAVLink_message:
    lat, lon, alt = v.origin_geo or (0, 0, 0)
    return mav.MAVLink_gps_global_origin_message(lat, lon, alt, int(t_s * 1e6))


def gps_raw_int(v: Vehicle, t_s: float) -> mav.MAVLink_message:
    f, h = v.flight, v.home_geo
    lat, lon, alt = ned_to_geodetic(h.lat_deg, h.lon_deg, h.alt_amsl_m, f.pos)
    fix = 0 if "gps" in f.faults or not v.has_gps else 3
    speed = round(math.hypot(f.vel[0], f.vel[1]) * 100)
    cog = round(math.degrees(math.atan2(f.vel[1], f.vel[0])) * 100) % 36000
    return mav.MAVLink_gps_raw_int_message(int(t_s * 1e6), fix, lat, lon, alt, 70, 90, speed,
                                           cog, 10 if fix else 0)


def vfr_hud(v: Vehicle, t_s: float) -> mav.MAVLink_message:
    f = v.flight
    speed = math.hypot(f.vel[0], f.vel[1])
    hdg = round(math.degrees(f.yaw_rad)) % 360
    alt = v.home_geo.alt_amsl_m - f.pos[2]
    return mav.MAVLink_vfr_hud_message(speed, speed, hdg, round(50 * v.thrust_ratio), alt,
                                       -f.vel[2])


def attitude_target(v: Vehicle, t_s: float) -> mav.MAVLink_message:
    q = _quaternion(v.roll_rad, v.pitch_rad, v.flight.yaw_rad)
    return mav.MAVLink_attitude_target_message(v.boot_ms(t_s), 0, q, 0.0, 0.0,
                                               v.yaw_rate_rad_s, 0.5 * v.thrust_ratio)


def position_target_local_ned(v: Vehicle, t_s: float) -> mav.MAVLink_message:
    g = v.flight.guidance
    vel = [0.0 if math.isnan(x) else x for x in g[3:6]]
    return mav.MAVLink_position_target_local_ned_message(
        v.boot_ms(t_s), mav.MAV_FRAME_LOCAL_NED, 0x0DC7, 0.0, 0.0, 0.0, *vel, 0.0, 0.0, 0.0,
        0.0 if math.isnan(g[9]) else g[9], 0.0)


def timesync(v: Vehicle, t_s: float) -> mav.MAVLink_message:
    return mav.MAVLink_timesync_message(0, int(t_s * 1e9))


def battery_status(v: Vehicle, t_s: float) -> mav.MAVLink_message:
    b = v.flight.battery
    volts = [min(65534, round(b.voltage_v * 1000))] + [65535] * 9
    return mav.MAVLink_battery_status_message(
        0, S.MAV_BATTERY_FUNCTION_ALL, S.MAV_BATTERY_TYPE_LIPO, 32767, volts,
        _i16(b.current_a * 100), round(b.consumed_mah), -1, round(100 * b.remaining))


def autopilot_version(v: Vehicle, t_s: float) -> mav.MAVLink_message:
    zeros8 = [0] * 8
    return mav.MAVLink_autopilot_version_message(
        CAPABILITIES, v.flavour.sw_version, v.flavour.sw_version, 0, 0, zeros8, zeros8, zeros8,
        0, 0, (0x5349544C << 32) | v.sys_id)


Builder = Callable[["Vehicle", float], mav.MAVLink_message]
BUILDERS: dict[int, Builder] = {
    S.MAVLINK_MSG_ID_HEARTBEAT: heartbeat,
    S.MAVLINK_MSG_ID_SYS_STATUS: sys_status,
    S.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: extended_sys_state,
    S.MAVLINK_MSG_ID_LOCAL_POSITION_NED: local_position_ned,
    S.MAVLINK_MSG_ID_ATTITUDE: attitude,
    S.MAVLINK_MSG_ID_ATTITUDE_QUATERNION: attitude_quaternion,
    S.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: global_position_int,
    S.MAVLINK_MSG_ID_HOME_POSITION: home_position,
    S.MAVLINK_MSG_ID_BATTERY_STATUS: battery_status,
    S.MAVLINK_MSG_ID_AUTOPILOT_VERSION: autopilot_version,
}
"""Messages that REQUEST_MESSAGE can ask for (--ideal)."""

REAL_BUILDERS: dict[int, Builder] = {
    **BUILDERS,
    S.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN: gps_global_origin,
    S.MAVLINK_MSG_ID_GPS_RAW_INT: gps_raw_int,
    S.MAVLINK_MSG_ID_VFR_HUD: vfr_hud,
    S.MAVLINK_MSG_ID_ATTITUDE_TARGET: attitude_target,
    S.MAVLINK_MSG_ID_POSITION_TARGET_LOCAL_NED: position_target_local_ned,
    S.MAVLINK_MSG_ID_TIMESYNC: timesync,
}
"""Messages of the realistic vehicle (streamable and requestable; AUTOPILOT_VERSION only on
request)."""
NEEDS_ORIGIN = frozenset((S.MAVLINK_MSG_ID_LOCAL_POSITION_NED, S.MAVLINK_MSG_ID_GLOBAL_POSITION_INT,
                          S.MAVLINK_MSG_ID_HOME_POSITION, S.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN,
                          S.MAVLINK_MSG_ID_POSITION_TARGET_LOCAL_NED))
"""Not sent (realistic) while the estimator has no origin."""

DEFAULT_RATES_HZ: dict[int, float] = {
    S.MAVLINK_MSG_ID_HEARTBEAT: 1.0,
    S.MAVLINK_MSG_ID_SYS_STATUS: 1.0,
    S.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: 5.0,
    S.MAVLINK_MSG_ID_LOCAL_POSITION_NED: 30.0,
    S.MAVLINK_MSG_ID_ATTITUDE: 10.0,
    S.MAVLINK_MSG_ID_ATTITUDE_QUATERNION: 0.0,
    S.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: 10.0,
    S.MAVLINK_MSG_ID_HOME_POSITION: 0.5,
    S.MAVLINK_MSG_ID_BATTERY_STATUS: 0.5,
}
"""Streamed messages and their rates at boot (0: off until SET_MESSAGE_INTERVAL)."""

DATA_STREAMS: dict[int, tuple[int, ...]] = {
    S.MAV_DATA_STREAM_EXTENDED_STATUS: (S.MAVLINK_MSG_ID_SYS_STATUS,
                                        S.MAVLINK_MSG_ID_EXTENDED_SYS_STATE),
    S.MAV_DATA_STREAM_POSITION: (S.MAVLINK_MSG_ID_LOCAL_POSITION_NED,
                                 S.MAVLINK_MSG_ID_GLOBAL_POSITION_INT),
    S.MAV_DATA_STREAM_EXTRA1: (S.MAVLINK_MSG_ID_ATTITUDE,),
    S.MAV_DATA_STREAM_EXTRA3: (S.MAVLINK_MSG_ID_BATTERY_STATUS,),
}
"""ArduPilot REQUEST_DATA_STREAM groups (MAV_DATA_STREAM_ALL = all of them)."""


class Streams:
    """Per-message intervals and due times; :meth:`due` yields what to send now.

    ``defaults``: rates at boot [Hz] (and for interval 0); ``streamable``: the ids
    SET_MESSAGE_INTERVAL accepts (default: those of ``defaults``).
    """

    def __init__(self, t_s: float = 0.0, defaults: dict[int, float] | None = None,
                 streamable: frozenset[int] | None = None) -> None:
        self.defaults = DEFAULT_RATES_HZ if defaults is None else defaults
        self.streamable = frozenset(self.defaults) if streamable is None else streamable
        self.interval_s: dict[int, float] = {}
        self._next_s: dict[int, float] = {}
        self._next_min_s = math.inf
        self.skipped = 0
        """Messages not sent because a tick came later than their whole interval."""
        for msg_id, hz in self.defaults.items():
            self.set_rate(msg_id, hz, t_s)

    def set_rate(self, msg_id: int, hz: float, t_s: float) -> None:
        """Rate [Hz], capped at MAX_RATE_HZ; <= 0 stops the stream."""
        if hz <= 0:
            self.interval_s.pop(msg_id, None)
            self._next_s.pop(msg_id, None)
        else:
            self.interval_s[msg_id] = 1.0 / min(hz, MAX_RATE_HZ)
            self._next_s[msg_id] = t_s
        self._next_min_s = min(self._next_s.values(), default=math.inf)

    def set_interval_us(self, msg_id: int, interval_us: float, t_s: float) -> bool:
        """SET_MESSAGE_INTERVAL semantics: -1 stop, 0 default, > 0 interval. False: unknown."""
        if msg_id not in self.streamable:
            return False
        if interval_us == 0:
            hz = self.defaults.get(msg_id, 0.0)
        else:
            hz = 1e6 / interval_us if interval_us > 0 else 0.0
        self.set_rate(msg_id, hz, t_s)
        return True

    def interval_us(self, msg_id: int) -> int:
        """MESSAGE_INTERVAL value: -1 off, 0 not available, else µs."""
        if msg_id not in self.streamable:
            return 0
        interval = self.interval_s.get(msg_id)
        return -1 if interval is None else round(interval * 1e6)

    def restart(self, t_s: float) -> None:
        """Every stream due now (the MAVLink module comes up)."""
        for msg_id in self._next_s:
            self._next_s[msg_id] = t_s
        self._next_min_s = min(self._next_s.values(), default=math.inf)

    def due(self, t_s: float) -> list[int]:
        """Message ids due at t_s (advances their schedule without drift)."""
        if t_s < self._next_min_s:
            return []
        out = []
        for msg_id, next_s in self._next_s.items():
            if t_s >= next_s:
                out.append(msg_id)
                interval = self.interval_s[msg_id]
                next_s += interval
                if next_s <= t_s:
                    self.skipped += int((t_s - next_s) / interval) + 1
                    next_s = t_s + interval
                self._next_s[msg_id] = next_s
        self._next_min_s = min(self._next_s.values())
        return out

