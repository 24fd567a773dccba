"""One simulated autopilot on the wire: MAVLink messages in, replies and telemetry out. Pure.

No sockets and no clock: :meth:`Vehicle.handle` takes a decoded message and ``t_s`` and returns
the replies for its sender; :meth:`Vehicle.tick` takes the new kinematics and returns the
telemetry due (for every peer). Flight logic lives in flight.py, message builders in
telemetry.py, flavour tables in flavour.py. Behaviour follows ../shared/MAVLINK_VEHICLE.md.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import TypeAlias

import numpy as np
from pymavlink.dialects.v20 import common as mav

from sitl_mock import telemetry as tm
from sitl_mock.config import HomeGeo, VehicleConfig
from sitl_mock.estimator import Estimator
from sitl_mock.flavour import FLAVOURS, REALISM, Flavour, Realism
from sitl_mock.flight import Flight
from sitl_mock.params import REAL32, ParamTable
from sitl_mock.real_flight import RealFlight

Msg: TypeAlias = mav.MAVLink_message
"""A decoded message (pymavlink has no stubs: its fields are read unchecked)."""
UNSUPPORTED = mav.MAV_RESULT_UNSUPPORTED
ACCEPTED = mav.MAV_RESULT_ACCEPTED
FORCE_MAGIC = 21196
"""param2 of COMPONENT_ARM_DISARM that forces arming/disarming."""
NAN = math.nan
DEFAULT_HOME = HomeGeo()
_BODY_FRAMES = (mav.MAV_FRAME_BODY_NED, mav.MAV_FRAME_BODY_OFFSET_NED, mav.MAV_FRAME_BODY_FRD)
_NED_FRAMES = (mav.MAV_FRAME_LOCAL_NED, mav.MAV_FRAME_LOCAL_OFFSET_NED)
_GLOBAL_FRAMES = (mav.MAV_FRAME_GLOBAL, mav.MAV_FRAME_GLOBAL_INT,
                  mav.MAV_FRAME_GLOBAL_RELATIVE_ALT, mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT)
REAL_STREAMABLE = frozenset(tm.REAL_BUILDERS) - {mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION}


@dataclass(slots=True)
class VehicleStats:
    """Counters of messages the vehicle dropped or could not use."""

    foreign: int = 0
    """target_system neither 0 nor ours: dropped."""
    bad_component: int = 0
    """target_component neither 0 nor 1: dropped."""
    setpoints_ignored: int = 0
    """SET_POSITION_TARGET_* with no usable velocity/acceleration (e.g. position-only)."""
    setpoints_bad_frame: int = 0
    commands: int = 0
    commands_unsupported: int = 0
    unhandled: int = 0
    """Well-formed messages of a type the vehicle does not act on."""
    param_unknown: int = 0
    handler_errors: int = 0
    """Exceptions inside a handler (a bug; the message is dropped, the vehicle lives on)."""


def _finite(x: float) -> bool:
    return x is not None and math.isfinite(x)


def _name(param_id: bytes | str) -> str:
    if isinstance(param_id, bytes):
        param_id = param_id.decode("ascii", "replace")
    return param_id.rstrip("\x00")


class Vehicle:
    """MAVLink behaviour of one vehicle (sysid ``cfg.sys_id``, component 1)."""

    def __init__(self, cfg: VehicleConfig, home_geo: HomeGeo = DEFAULT_HOME,
                 t_s: float = 0.0, seed: int = 0) -> None:
        self.sys_id = cfg.sys_id
        self.flavour: Flavour = FLAVOURS[cfg.flavour]
        self.real: Realism | None = None if cfg.ideal else REALISM[cfg.flavour]
        """Measured behaviour of the real autopilot; None with --ideal."""
        self.rng = np.random.default_rng([seed, cfg.sys_id])
        """Draws of the measured ranges (start-up, land detector, z offset)."""
        self.noise_rng = np.random.default_rng([seed, cfg.sys_id, 1])
        """Estimate noise (its own stream: message rates do not shift the draws above)."""
        self.param_table = param_table(cfg.flavour, self.real, cfg.sys_id)
        self.params = self.param_table.values
        for name, value in cfg.params:
            if name not in self.params:
                raise ValueError(f"unknown {cfg.flavour} parameter {name!r}")
            self.params[name] = float(value)
        self.home_geo = home_geo
        self.ekf_warmup_s = cfg.ekf_warmup_s
        self.flight = self._new_flight(cfg.start_ned_m)
        self._sync_params()
        self.velocity_bug = cfg.velocity_bug
        self.heading_error_rad = math.radians(cfg.heading_error_deg)
        self._pending_fault = cfg.sensor_fault
        self.stats = VehicleStats()
        self.roll_rad = self.pitch_rad = self.yaw_rate_rad_s = 0.0
        self.thrust_ratio = 0.0
        self.last_gcs_heartbeat_s = -math.inf
        self._pending_sp: list[tuple[float, tuple[list[float], list[float], float, float]]] = []
        self._reboot_due = False
        self.estimator: Estimator | None = None
        self._boot(list(cfg.start_ned_m), t_s)
        self._handlers: dict[int, Callable[[Msg, float], list[Msg]]] = {
            mav.MAVLINK_MSG_ID_HEARTBEAT: self._on_heartbeat,
            mav.MAVLINK_MSG_ID_COMMAND_LONG: self._on_command_long,
            mav.MAVLINK_MSG_ID_COMMAND_INT: self._on_command_int,
            mav.MAVLINK_MSG_ID_SET_POSITION_TARGET_LOCAL_NED: self._on_setpoint,
            mav.MAVLINK_MSG_ID_SET_POSITION_TARGET_GLOBAL_INT: self._on_setpoint,
            mav.MAVLINK_MSG_ID_SET_MODE: self._on_set_mode,
            mav.MAVLINK_MSG_ID_PARAM_REQUEST_LIST: self._on_param_list,
            mav.MAVLINK_MSG_ID_PARAM_REQUEST_READ: self._on_param_read,
            mav.MAVLINK_MSG_ID_PARAM_SET: self._on_param_set,
            mav.MAVLINK_MSG_ID_PING: self._on_ping,
            mav.MAVLINK_MSG_ID_TIMESYNC: self._on_timesync,
            mav.MAVLINK_MSG_ID_REQUEST_DATA_STREAM: self._on_request_data_stream,
        }
        if self.real is not None:
            self._handlers[mav.MAVLINK_MSG_ID_SET_GPS_GLOBAL_ORIGIN] = self._on_set_origin
        self.builders = tm.BUILDERS if self.real is None else tm.REAL_BUILDERS

    def _new_flight(self, start_ned_m: tuple[float, ...] | list[float]) -> Flight:
        s = (float(start_ned_m[0]), float(start_ned_m[1]), float(start_ned_m[2]))
        kind = Flight if self.real is None else RealFlight
        flight = kind(self.flavour, self.params, s, self.real, self.rng)
        flight.home_amsl_m = self.home_geo.alt_amsl_m
        return flight

    def _boot(self, boot_ned_m: list[float], t_s: float) -> None:
        """(Re)start the autopilot software: streams and estimator from scratch."""
        self.boot_s = t_s
        self._mode_seen = self.flight.mode_version
        self._home_seen = self.flight.home_version
        if self.real is None:
            self.streams = tm.Streams(t_s)
            return
        self.streams = tm.Streams(t_s, dict(self.real.streams_hz), REAL_STREAMABLE)
        self.estimator = Estimator(self.real, self.flavour.name, self.home_geo, boot_ned_m, t_s,
                                   self.rng, self.ekf_warmup_s, self.noise_rng)
        self._since_boot_s = -1.0
        self._origin_told: tuple[int, int, int] | None = None
        self.flight.has_position = False
        self.flight.not_ready = self.estimator.not_ready(t_s)

    # ------------------------------------------------------------------ frame
    def boot_ms(self, t_s: float) -> int:
        """time_boot_ms of a message sent at t_s."""
        return int((t_s - self.boot_s) * 1000.0) & 0xFFFFFFFF

    def local_ned(self, pos_ned_m: list[float], noisy: bool = False) -> list[float]:
        """A fleet-frame position as this vehicle reports it (--ideal: unchanged)."""
        if self.estimator is None:
            return list(pos_ned_m)
        return self.estimator.local_ned(pos_ned_m, noisy)

    @property
    def origin_geo(self) -> tuple[int, int, int] | None:
        """GPS_GLOBAL_ORIGIN (lat degE7, lon degE7, alt mm), None until the EKF has one."""
        return None if self.estimator is None else self.estimator.origin_geo

    @property
    def has_gps(self) -> bool:
        """A GPS feeds the estimator (realistic PX4: SYS_HAS_GPS, and no GPS fault)."""
        return "gps" not in self.flight.faults and self.params.get("SYS_HAS_GPS", 1.0) != 0.0

    def uninit(self, t_s: float) -> bool:
        """HEARTBEAT system_status UNINIT (realistic PX4 start-up, or without an origin)."""
        return self.estimator is not None and self.estimator.uninit(t_s)

    # ------------------------------------------------------------------ inputs
    def handle(self, msg: Msg, t_s: float) -> list[Msg]:
        """Replies (for the sender) to one decoded message; drops messages for others."""
        if self.estimator is not None and \
                self.estimator.since_boot(t_s) < self.estimator.real.telemetry_from_s:
            return []  # the MAVLink module is not up yet
        target = getattr(msg, "target_system", 0)
        if target not in (0, self.sys_id):
            self.stats.foreign += 1
            return []
        if getattr(msg, "target_component", 0) not in (0, mav.MAV_COMP_ID_AUTOPILOT1):
            self.stats.bad_component += 1
            return []
        handler = self._handlers.get(msg.get_msgId())
        if handler is None:
            self.stats.unhandled += 1
            return []
        try:
            return handler(msg, t_s)
        except Exception:  # a handler bug must not take the vehicle down; counted, tests assert 0
            self.stats.handler_errors += 1
            return []

    def inject_fault(self, sensor: str, t_s: float) -> None:
        """Fail a sensor now (see Flight.inject_fault)."""
        self.flight.inject_fault(sensor, t_s)

    def tick(self, t_s: float, dt_s: float, pos: list[float], vel: list[float], roll_rad: float,
             pitch_rad: float, yaw_rad: float, yaw_rate_rad_s: float, on_ground: bool,
             thrust_ratio: float) -> list[Msg]:
        """Advance timers with the new kinematics [m, m/s; NED]; return the telemetry due."""
        self.roll_rad, self.pitch_rad, self.yaw_rate_rad_s = roll_rad, pitch_rad, yaw_rate_rad_s
        self.thrust_ratio = thrust_ratio
        if self._reboot_due:
            self._reboot(pos, t_s)
        while self._pending_sp and self._pending_sp[0][0] <= t_s:
            due_s, (v_sp, a_sp, yaw_sp, rate_sp) = self._pending_sp.pop(0)
            rx_s = due_s - self.real.setpoint_delay_s if self.real else t_s
            self.flight.setpoint(v_sp, a_sp, yaw_sp, rate_sp, t_s, rx_s)
        f = self.flight
        f.update(t_s, dt_s, pos, vel, yaw_rad, on_ground, thrust_ratio)
        if self._pending_fault is not None and t_s >= self._pending_fault.at_s:
            f.inject_fault(self._pending_fault.sensor, t_s)
            self._pending_fault = None
        est = self.estimator
        if est is not None:
            f.events.extend(est.update(t_s, self.has_gps))
            f.has_position = est.origin_ned_m is not None
            f.not_ready = est.not_ready(t_s)
            since, before = est.since_boot(t_s), self._since_boot_s
            self._since_boot_s = since
            if since < est.real.telemetry_from_s:
                return []
            if since < est.real.first_heartbeat_s:
                self._mode_seen, self._home_seen = f.mode_version, f.home_version
            elif before < est.real.first_heartbeat_s:
                self.streams.restart(t_s)  # HEARTBEAT and the rest start now
            if before < est.real.home_s <= since:
                self._home_seen = -1  # HOME_POSITION at once when home is set
        out: list[Msg] = []
        if f.events:
            out += [mav.MAVLink_statustext_message(sev, text.encode("ascii", "replace")[:50])
                    for sev, text in f.events]
            f.events.clear()
        if f.mode_version != self._mode_seen:  # tell clients at once, not at the next 1 Hz
            self._mode_seen = f.mode_version
            out.append(tm.heartbeat(self, t_s))
        if self._origin_due(t_s):     # PX4: once when the EKF gets its origin, not streamed
            self._origin_told = self.origin_geo
            out.append(tm.gps_global_origin(self, t_s))
        if f.home_version != self._home_seen:
            self._home_seen = f.home_version
            if est is None or est.available(mav.MAVLINK_MSG_ID_HOME_POSITION, t_s):
                out.append(tm.home_position(self, t_s))
        for msg_id in self.streams.due(t_s):
            if est is None or est.available(msg_id, t_s):
                out.append(self.builders[msg_id](self, t_s))
        return out

    def _reboot(self, pos: list[float], t_s: float) -> None:
        """MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN: fresh flight state, streams and estimator where
        the vehicle stands (disarmed on the ground; the battery keeps its charge)."""
        self._reboot_due = False
        battery = self.flight.battery
        self._pending_sp.clear()
        self.flight = self._new_flight([pos[0], pos[1], 0.0])
        self.flight.battery = battery
        self._sync_params()
        self._boot(pos, t_s)

    @property
    def guidance(self) -> list[float]:
        """Guidance row for fleet.py."""
        return self.flight.guidance

    # ---------------------------------------------------------------- handlers
    def _on_heartbeat(self, msg: Msg, t_s: float) -> list[Msg]:
        if msg.type == mav.MAV_TYPE_GCS:
            self.last_gcs_heartbeat_s = t_s
        return []

    def _ack(self, msg: Msg, command: int, result: int) -> Msg:
        return mav.MAVLink_command_ack_message(command, result, 0, 0, msg.get_srcSystem(),
                                               msg.get_srcComponent())

    def _on_command_long(self, msg: Msg, t_s: float) -> list[Msg]:
        p = (msg.param1, msg.param2, msg.param3, msg.param4, msg.param5, msg.param6, msg.param7)
        return self._command(msg, msg.command, p, t_s)

    def _on_command_int(self, msg: Msg, t_s: float) -> list[Msg]:
        p = (msg.param1, msg.param2, msg.param3, msg.param4, float(msg.x), float(msg.y), msg.z)
        return self._command(msg, msg.command, p, t_s)

    def _command(self, msg: Msg, command: int, p: tuple[float, ...], t_s: float) -> list[Msg]:
        self.stats.commands += 1
        extra: list[Msg] = []
        result = self._run_command(command, p, t_s, extra)
        if result == UNSUPPORTED:
            self.stats.commands_unsupported += 1
        return [self._ack(msg, command, result), *extra]

    def _run_command(self, command: int, p: tuple[float, ...], t_s: float,
                     extra: list[Msg]) -> int:
        f, fl = self.flight, self.flavour
        if command == mav.MAV_CMD_COMPONENT_ARM_DISARM:
            force = _finite(p[1]) and round(p[1]) == FORCE_MAGIC
            arm = _finite(p[0]) and p[0] >= 0.5
            return (f.arm(t_s, force) if arm else f.disarm(t_s, force))[0]
        if command == mav.MAV_CMD_NAV_TAKEOFF:
            return f.takeoff(self._takeoff_alt(p[6]), t_s)[0]
        if command == mav.MAV_CMD_NAV_LAND:
            return f.request_mode(fl.mode(fl.land_mode), t_s)[0]
        if command == mav.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            return f.request_mode(fl.mode(fl.rtl_mode), t_s)[0]
        if command == mav.MAV_CMD_NAV_LOITER_UNLIM:
            return f.request_mode(fl.mode("LOITER"), t_s)[0]
        if command == mav.MAV_CMD_DO_SET_MODE:
            custom = fl.decode_set_mode(p[0], p[1], p[2])
            return f.request_mode(None if custom is None else fl.by_custom(custom), t_s)[0]
        if command == mav.MAV_CMD_SET_MESSAGE_INTERVAL:
            ok = _finite(p[0]) and _finite(p[1]) and self.streams.set_interval_us(
                int(p[0]), p[1], t_s)
            return ACCEPTED if ok else UNSUPPORTED
        if command == mav.MAV_CMD_GET_MESSAGE_INTERVAL and _finite(p[0]):
            extra.append(mav.MAVLink_message_interval_message(
                int(p[0]), self.streams.interval_us(int(p[0]))))
            return ACCEPTED
        if command in (mav.MAV_CMD_REQUEST_MESSAGE, mav.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES):
            msg_id = (mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION
                      if command == mav.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES
                      else int(p[0]) if _finite(p[0]) else -1)
            builder = self.builders.get(msg_id)
            if builder is None:
                return UNSUPPORTED
            if self.estimator is None or msg_id == mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION \
                    or self.estimator.available(msg_id, t_s):
                extra.append(builder(self, t_s))
            return ACCEPTED
        if command == mav.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN and self.real is not None:
            if not (_finite(p[0]) and round(p[0]) == 1):
                return UNSUPPORTED
            if f.armed:
                return fl.reject
            self._reboot_due = True
            return ACCEPTED
        return UNSUPPORTED

    def _takeoff_alt(self, p7: float) -> float | None:
        """Takeoff altitude above home [m]: PX4 param7 is AMSL, ArduPilot's is relative."""
        if not _finite(p7):
            return None
        if self.flavour.name == "px4":
            return p7 - (self.home_geo.alt_amsl_m - self.flight.home_ned[2])
        return p7

    def _on_set_mode(self, msg: Msg, t_s: float) -> list[Msg]:
        """Legacy SET_MODE message: no ack (as ArduPilot)."""
        if msg.base_mode & mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            self.flight.request_mode(self.flavour.by_custom(msg.custom_mode), t_s)
        else:
            self.flight.request_mode(None, t_s)
        return []

    def _on_setpoint(self, msg: Msg, t_s: float) -> list[Msg]:
        frame, mask = msg.coordinate_frame, msg.type_mask
        if msg.get_msgId() == mav.MAVLINK_MSG_ID_SET_POSITION_TARGET_GLOBAL_INT:
            body = False
            ok = frame in _GLOBAL_FRAMES
        else:
            body = frame in _BODY_FRAMES
            ok = body or frame in _NED_FRAMES
        if not ok:
            self.stats.setpoints_bad_frame += 1
            return []
        force = mask & mav.POSITION_TARGET_TYPEMASK_FORCE_SET
        vel = [x if _finite(x) and not mask & bit else NAN
               for x, bit in ((msg.vx, 8), (msg.vy, 16), (msg.vz, 32))]
        acc = [x if _finite(x) and not mask & bit and not force and not _finite(v) else NAN
               for x, bit, v in ((msg.afx, 64, vel[0]), (msg.afy, 128, vel[1]),
                                 (msg.afz, 256, vel[2]))]
        if not any(math.isfinite(x) for x in vel + acc):
            self.stats.setpoints_ignored += 1  # position-only (or empty): not emulated
            return []
        if body:
            vel, acc = self._body_to_ned(vel), self._body_to_ned(acc)
        if self.heading_error_rad:      # its NED is its estimate's: truly the setpoint turned back
            vel, acc = (tm.turn_ne(x, -self.heading_error_rad) for x in (vel, acc))
        yaw = msg.yaw if not mask & 1024 and _finite(msg.yaw) else NAN
        yaw_rate = msg.yaw_rate if not mask & 2048 and _finite(msg.yaw_rate) else NAN
        if self.real is None:
            self.flight.setpoint(vel, acc, yaw, yaw_rate, t_s)
        else:  # the controller sees it after the measured transport delay
            self._pending_sp.append((t_s + self.real.setpoint_delay_s, (vel, acc, yaw, yaw_rate)))
        return []

    def _origin_due(self, t_s: float) -> bool:
        """Realistic PX4 sends GPS_GLOBAL_ORIGIN once, when its origin is (re)set, from its first
        HEARTBEAT on (measured by bench/autopilot_table.py: one message unasked, at 1.5-1.6 s;
        echoed at once after SET_GPS_GLOBAL_ORIGIN)."""
        est = self.estimator
        if est is None or self.flavour.name != "px4" or self.origin_geo is None:
            return False
        return self.origin_geo != self._origin_told \
            and est.since_boot(t_s) >= est.real.first_heartbeat_s

    def _on_set_origin(self, msg: Msg, t_s: float) -> list[Msg]:
        """SET_GPS_GLOBAL_ORIGIN: PX4 uses it without GPS; ArduPilot until it has an origin."""
        est = self.estimator
        assert est is not None
        px4 = self.flavour.name == "px4"
        if (px4 and self.has_gps) or (not px4 and est.origin_ned_m is not None):
            return []  # ignored
        h = self.home_geo
        ned = tm.geodetic_to_ned(h.lat_deg, h.lon_deg, h.alt_amsl_m, msg.latitude / 1e7,
                                 msg.longitude / 1e7, h.alt_amsl_m)
        if px4:  # height from vision, not the origin: a non-zero altitude only shifts local z
            ned[2] = msg.altitude / 1000.0
        else:
            ned[2] = h.alt_amsl_m - msg.altitude / 1000.0
        est.set_origin(ned, (msg.latitude, msg.longitude, msg.altitude))
        if self.real is not None and self.real.texts["origin"]:
            self.flight.events.append((mav.MAV_SEVERITY_INFO, self.real.texts["origin"]))
        return []

    def _body_to_ned(self, v: list[float]) -> list[float]:
        """Forward-right-down (heading only) to north-east-down [same unit]. One unused
        horizontal axis counts as 0; both unused stay unused; down passes through."""
        c, s = math.cos(self.flight.yaw_rad), math.sin(self.flight.yaw_rad)
        fwd, right = (0.0 if math.isnan(v[0]) else v[0]), (0.0 if math.isnan(v[1]) else v[1])
        if math.isnan(v[0]) and math.isnan(v[1]):
            return [NAN, NAN, v[2]]
        return [c * fwd - s * right, s * fwd + c * right, v[2]]

    # ------------------------------------------------------------- parameters
    def _param_value(self, name: str) -> Msg:
        return self.param_table.message(name)

    def _on_param_list(self, msg: Msg, t_s: float) -> list[Msg]:
        return [self._param_value(name) for name in self.params]

    def _on_param_read(self, msg: Msg, t_s: float) -> list[Msg]:
        names = list(self.params)
        if msg.param_index >= 0:
            if msg.param_index < len(names):
                return [self._param_value(names[msg.param_index])]
        elif (name := _name(msg.param_id)) in self.params:
            return [self._param_value(name)]
        self.stats.param_unknown += 1
        return []

    def _on_param_set(self, msg: Msg, t_s: float) -> list[Msg]:
        name = _name(msg.param_id)
        if name not in self.params:
            self.stats.param_unknown += 1
            return []
        if self.param_table.set_from_wire(name, msg.param_value, msg.param_type):
            self._sync_params()
        return [self._param_value(name)]

    def _sync_params(self) -> None:
        b, px4 = self.flight.battery, self.flavour.name == "px4"
        b.capacity_mah = self.params["BAT1_CAPACITY" if px4 else "BATT_CAPACITY"]
        if px4:
            b.n_cells = max(1, round(self.params["BAT1_N_CELLS"]))

    # ------------------------------------------------------------------ misc
    def _on_ping(self, msg: Msg, t_s: float) -> list[Msg]:
        if msg.target_system != 0:  # an answer to someone's ping, not a request
            return []
        return [mav.MAVLink_ping_message(msg.time_usec, msg.seq, msg.get_srcSystem(),
                                         msg.get_srcComponent())]

    def _on_timesync(self, msg: Msg, t_s: float) -> list[Msg]:
        if msg.tc1 != 0:
            return []
        return [mav.MAVLink_timesync_message(int(t_s * 1e9), msg.ts1)]

    def _on_request_data_stream(self, msg: Msg, t_s: float) -> list[Msg]:
        """ArduPilot's legacy stream groups (PX4 ignores the message)."""
        if self.flavour.name != "ardupilot":
            self.stats.unhandled += 1
            return []
        groups = (tm.DATA_STREAMS.values() if msg.req_stream_id == mav.MAV_DATA_STREAM_ALL
                  else [tm.DATA_STREAMS.get(msg.req_stream_id, ())])
        hz = float(msg.req_message_rate) if msg.start_stop else 0.0
        for ids in groups:
            for msg_id in ids:
                self.streams.set_rate(msg_id, hz, t_s)
        return []


def param_table(flavour: str, real: Realism | None, sys_id: int) -> ParamTable:
    """The parameter set of a vehicle: --ideal's all-REAL32 table or the autopilot's own."""
    if real is None:
        sysid = "MAV_SYS_ID" if flavour == "px4" else "SYSID_THISMAV"
        table = ParamTable([(n, v, REAL32) for n, v in FLAVOURS[flavour].params], False, sysid)
    else:
        table = ParamTable(list(real.params), real.param_bytewise, real.sysid_param)
    table.values[table.read_only] = float(sys_id)
    return table
