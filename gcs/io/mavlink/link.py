"""One vehicle's MAVLink link: pymavlink as codec only, commands with acknowledgement.

A link is one route on a transport (gcs/io/mavlink/transport.py: udpin, udpout, tcp, tcpin,
serial; several vehicles may share one), attached while the link is entered (async context
manager). The transport delivers only frames from this vehicle's system id and locked peer that
are addressed to us. Telemetry is latest-value-wins. The link is *up* while HEARTBEATs arrive
within ``link_timeout_s``.

Wire units become SI here only (LOCAL_POSITION_NED is already m and m/s).
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from pymavlink.dialects.v20 import common as mav

from gcs.errors import CommandRejected, LinkTimeout
from gcs.io.mavlink.autopilots import Autopilot, adapter_for, unhealthy_bits
from gcs.io.mavlink.setpoints import send_velocities
from gcs.io.mavlink.telemetry_table import SAFETY_ARMED, Column, TelemetryTable
from gcs.io.mavlink.transport import LinkStats, Route, Transport, layout_changed
from gcs.settings import VehicleSettings, parse_peer

#: SET_POSITION_TARGET_LOCAL_NED mask (bits set = ignore; velocity setpoints: see
#: drca_common.setpoint_frames): acceleration in x, y and velocity in z: ignore x, y, z, vx,
#: vy, afz, yaw, yaw_rate.
MASK_ACCEL_XY_VEL_Z = 0x0D1F
LANDED_ON_GROUND = mav.MAV_LANDED_STATE_ON_GROUND
#: Arming refused by a vehicle with healthy sensors: retried this often, this long [s].
ARM_RETRY_S, ARM_RETRY_FOR_S = 1.0, 10.0
#: Commands logged at DEBUG only (many per connect); every other accepted command is INFO.
_QUIET_COMMANDS = frozenset({mav.MAV_CMD_SET_MESSAGE_INTERVAL, mav.MAV_CMD_REQUEST_MESSAGE})

log = logging.getLogger(__name__)


def _result_name(result: int) -> str:
    entry = mav.enums["MAV_RESULT"].get(result)
    return entry.name if entry is not None else f"MAV_RESULT({result})"


def _command_name(command: int) -> str:
    entry = mav.enums["MAV_CMD"].get(command)
    return entry.name if entry is not None else f"MAV_CMD({command})"


@dataclass
class Telemetry:
    """Latest values from one vehicle; times are the link clock's [s]. The fields of type
    Column live in a TelemetryTable row (``table_row``): the control loop reads them for every
    vehicle at once (gcs/io/mavlink/telemetry_table.py)."""

    heartbeat_t_s: Column = Column("time")
    autopilot: int | None = None
    base_mode: Column = Column("int")
    custom_mode: Column = Column("int")
    system_status: int = 0
    position_t_s: Column = Column("time")
    position_boot_s: Column = Column("time")
    """LOCAL_POSITION_NED's own sample time (time_boot_ms) [s; the autopilot's clock]."""
    pos_ned_m: Column = Column("vec3")
    vel_ned_m_s: Column = Column("vec3")
    landed_state: Column = Column("landed")
    landed_state_t_s: Column = Column("time")
    statustext: list[tuple[int, str]] = field(default_factory=list)
    """The last 20 (severity, text)."""
    statustext_count: Column = Column("int")
    """STATUSTEXTs received so far (the list keeps the last 20)."""
    arming_changes: Column = Column("int")
    """Heartbeats so far whose armed flag changed (arming and disarming alike)."""
    origin_geo: tuple[float, float, float] | None = None
    """GPS_GLOBAL_ORIGIN (lat_deg, lon_deg, alt_m AMSL): the origin of LOCAL_POSITION_NED."""
    global_t_s: float = -math.inf
    global_geo: tuple[float, float, float] = (math.nan, math.nan, math.nan)
    """GLOBAL_POSITION_INT (lat_deg, lon_deg, alt_m AMSL)."""
    sensors_present: int = 0
    sensors_enabled: int = 0
    sensors_health: int = 0
    """SYS_STATUS onboard_control_sensors_present / _enabled / _health (MAV_SYS_STATUS_SENSOR
    bits)."""
    sys_status_t_s: float = -math.inf
    battery_voltage_v: float = math.nan
    """SYS_STATUS voltage_battery [V]; NaN: not sent (UINT16_MAX) or no SYS_STATUS yet."""
    battery_remaining_pct: float = math.nan
    """SYS_STATUS battery_remaining [%, 0..100]; NaN: not estimated (-1) or none yet."""
    params: dict[str, tuple[float, int]] = field(default_factory=dict)
    """PARAM_VALUEs received, by name: (param_value as sent, MAV_PARAM_TYPE). Integers are
    encoded per autopilot (PX4 bytewise, ArduPilot as float): the adapter decodes them."""
    table_row: tuple[TelemetryTable, int] = field(init=False, repr=False, compare=False)
    """Where the Column fields live (set by the first one written, or TelemetryTable.bind)."""

    @property
    def armed(self) -> bool:
        return bool(self.base_mode & SAFETY_ARMED)


class VehicleLink:
    """The ground station's link to one vehicle."""

    def __init__(self, vehicle: VehicleSettings, transport: Transport, *,
                 now_s: Callable[[], float], link_timeout_s: float = 3.0) -> None:
        self.vehicle = vehicle
        self.sys_id = vehicle.system_id
        self.transport = transport
        self._route = None
        self._now_s = now_s
        self.link_timeout_s = link_timeout_s
        self.telemetry = Telemetry()
        self.stats = LinkStats()
        self.frame_ids = (0, 0, self.sys_id)
        """(source system, source component, target system) of every frame to the vehicle
        (the transport's codec's, set when the link is entered)."""
        self._acks: dict[int, asyncio.Future[int]] = {}
        self._heartbeat_event = asyncio.Event()

    @property
    def _route(self) -> Route | None:
        """The route on the transport while the link is entered, else None."""
        return self._entered_route

    @_route.setter
    def _route(self, route: Route | None) -> None:
        self._entered_route = route
        layout_changed()

    async def __aenter__(self) -> VehicleLink:
        peer = self.vehicle.peer
        self._route = self.transport.attach(
            self.sys_id, self._on_message, self.stats,
            None if peer is None else parse_peer(peer, f"vehicle {self.sys_id} peer"))
        mav_ = self.transport.codec.mav
        self.frame_ids = (mav_.srcSystem, mav_.srcComponent, self.sys_id)
        return self

    async def __aexit__(self, *exc: object) -> None:
        self._route = None      # the route stays on the transport: its counters are the summary's
        for fut in self._acks.values():
            fut.cancel()

    # ---- receive -------------------------------------------------------------------------
    def _on_message(self, msg: mav.MAVLink_message) -> None:
        self.stats.received += 1
        handler = _HANDLERS.get(msg.get_type())
        if handler is not None:
            handler(self, msg)

    def _on_heartbeat(self, msg: mav.MAVLink_heartbeat_message) -> None:
        if msg.get_srcComponent() != mav.MAV_COMP_ID_AUTOPILOT1:
            return
        t = self.telemetry
        was_up, was_armed, last_s = self.link_up(), t.armed, t.heartbeat_t_s
        t.heartbeat_t_s = self._now_s()
        t.autopilot, t.base_mode, t.custom_mode = msg.autopilot, msg.base_mode, msg.custom_mode
        t.system_status = msg.system_status
        self._heartbeat_event.set()
        if not was_up:
            self._log_connect(last_s)
        if t.armed != was_armed:
            t.arming_changes += 1
            log.info("vehicle %d: %s", self.sys_id, "armed" if t.armed else "disarmed",
                     extra={"vehicle": self.sys_id, "armed": t.armed})

    def _log_connect(self, last_heartbeat_s: float) -> None:
        t = self.telemetry
        autopilot = mav.enums["MAV_AUTOPILOT"].get(t.autopilot)
        fields = {"vehicle": self.sys_id, "endpoint": self.vehicle.endpoint,
                  "autopilot": autopilot.name if autopilot else t.autopilot}
        if math.isfinite(last_heartbeat_s):
            silent_s = t.heartbeat_t_s - last_heartbeat_s
            log.info("vehicle %d: link back after %.1f s without heartbeat", self.sys_id,
                     silent_s, extra={**fields, "silent_s": round(silent_s, 3)})
        else:
            log.info("vehicle %d: connected on %s (%s)", self.sys_id, self.vehicle.endpoint,
                     fields["autopilot"], extra=fields)

    def _on_local_position(self, msg: mav.MAVLink_local_position_ned_message) -> None:
        t = self.telemetry
        t.position_t_s = self._now_s()
        t.position_boot_s = msg.time_boot_ms * 1e-3
        t.pos_ned_m = (msg.x, msg.y, msg.z)
        t.vel_ned_m_s = (msg.vx, msg.vy, msg.vz)

    def _on_extended_sys_state(self, msg: mav.MAVLink_extended_sys_state_message) -> None:
        self.telemetry.landed_state = msg.landed_state
        self.telemetry.landed_state_t_s = self._now_s()

    def _on_statustext(self, msg: mav.MAVLink_statustext_message) -> None:
        t = self.telemetry
        t.statustext = [*t.statustext[-19:], (msg.severity, msg.text)]
        t.statustext_count += 1

    def _on_gps_global_origin(self, msg: mav.MAVLink_gps_global_origin_message) -> None:
        self.telemetry.origin_geo = (msg.latitude * 1e-7, msg.longitude * 1e-7,
                                     msg.altitude * 1e-3)

    def _on_global_position(self, msg: mav.MAVLink_global_position_int_message) -> None:
        t = self.telemetry
        t.global_t_s = self._now_s()
        t.global_geo = (msg.lat * 1e-7, msg.lon * 1e-7, msg.alt * 1e-3)

    def _on_sys_status(self, msg: mav.MAVLink_sys_status_message) -> None:
        t = self.telemetry
        t.sys_status_t_s = self._now_s()
        t.sensors_present = msg.onboard_control_sensors_present
        t.sensors_enabled = msg.onboard_control_sensors_enabled
        t.sensors_health = msg.onboard_control_sensors_health
        t.battery_voltage_v = math.nan if msg.voltage_battery == 0xFFFF \
            else msg.voltage_battery * 1e-3
        t.battery_remaining_pct = math.nan if msg.battery_remaining < 0 \
            else float(msg.battery_remaining)

    def _on_param_value(self, msg: mav.MAVLink_param_value_message) -> None:
        name = msg.param_id if isinstance(msg.param_id, str) else msg.param_id.decode()
        self.telemetry.params[name.rstrip("\x00")] = (float(msg.param_value), msg.param_type)

    def _on_ack(self, msg: mav.MAVLink_command_ack_message) -> None:
        fut = self._acks.get(msg.command)
        if fut is None or fut.done():
            return
        if msg.result == mav.MAV_RESULT_IN_PROGRESS:
            return
        fut.set_result(msg.result)

    # ---- state ---------------------------------------------------------------------------
    def link_up(self) -> bool:
        """A heartbeat from the autopilot arrived within link_timeout_s."""
        return bool(self._now_s() - self.telemetry.heartbeat_t_s <= self.link_timeout_s)

    async def wait_heartbeat(self, timeout_s: float) -> None:
        """Return at the first heartbeat, or raise LinkTimeout naming the vehicle."""
        try:
            async with asyncio.timeout(timeout_s):
                while not self.link_up():
                    self.send_heartbeat()
                    with contextlib.suppress(TimeoutError):
                        async with asyncio.timeout(0.5):
                            await self._heartbeat_event.wait()
                    self._heartbeat_event.clear()
        except TimeoutError as exc:
            note = self.transport.last_error
            raise LinkTimeout(f"vehicle {self.sys_id}: no heartbeat on {self.vehicle.endpoint} "
                              f"within {timeout_s:g} s" + (f" ({note})" if note else "")) from exc

    @property
    def autopilot(self) -> Autopilot:
        """The adapter for the autopilot its HEARTBEAT names (mode numbers and sequences)."""
        return adapter_for(self.telemetry.autopilot)

    def in_offboard(self) -> bool:
        """Is the vehicle in the mode that obeys our setpoints (PX4 OFFBOARD, ArduPilot GUIDED)?"""
        return self.autopilot.in_offboard(self.telemetry.custom_mode)

    # ---- send ----------------------------------------------------------------------------
    def _send(self, msg: mav.MAVLink_message) -> None:
        if self._route is not None and self.transport.send(self._route, msg):
            self.stats.sent += 1

    def send(self, msg: mav.MAVLink_message) -> None:
        """Any message to the vehicle (e.g. forwarded mocap)."""
        self._send(msg)

    def send_heartbeat(self) -> None:
        self._send(mav.MAVLink_heartbeat_message(
            mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID, 0, 0, mav.MAV_STATE_ACTIVE, 3))

    def send_velocity(self, vel_ned_m_s: np.ndarray) -> None:
        """Velocity setpoint [m/s; NED] (SET_POSITION_TARGET_LOCAL_NED, LOCAL_NED frame)."""
        for _, exc in send_velocities([self], np.asarray(vel_ned_m_s, float)[None, :]):
            raise exc

    def send_accel(self, acc_ne_m_s2: np.ndarray, vd_m_s: float) -> None:
        """Horizontal acceleration [m/s^2; NE] with a vertical velocity [m/s; down]."""
        an, ae = (float(x) for x in acc_ne_m_s2)
        self._send(mav.MAVLink_set_position_target_local_ned_message(
            0, self.sys_id, 1, mav.MAV_FRAME_LOCAL_NED, MASK_ACCEL_XY_VEL_Z,
            0, 0, 0, 0, 0, float(vd_m_s), an, ae, 0, 0, 0))
        self.stats.setpoints += 1

    async def command(self, command: int, *params: float, timeout_s: float = 0.5,
                      retries: int = 3) -> None:
        """COMMAND_LONG with acknowledgement: ``retries`` resends ``timeout_s`` apart.

        Raises CommandRejected (vehicle, command, MAV_RESULT name) or LinkTimeout.
        """
        values = [float(p) for p in params] + [0.0] * (7 - len(params))
        loop = asyncio.get_running_loop()
        fut: asyncio.Future[int] = loop.create_future()
        self._acks[command] = fut
        try:
            for attempt in range(retries + 1):
                self._send(mav.MAVLink_command_long_message(
                    self.sys_id, 1, command, attempt, *values))
                with contextlib.suppress(TimeoutError):
                    async with asyncio.timeout(timeout_s):
                        result = await asyncio.shield(fut)
                        break
            else:
                raise LinkTimeout(f"vehicle {self.sys_id}: {_command_name(command)} not "
                                  f"acknowledged after {retries + 1} tries")
        finally:
            self._acks.pop(command, None)
            if not fut.done():
                fut.cancel()
        if result != mav.MAV_RESULT_ACCEPTED:
            raise CommandRejected(self.sys_id, _command_name(command), _result_name(result))
        log.log(logging.DEBUG if command in _QUIET_COMMANDS else logging.INFO,
                "vehicle %d: %s accepted", self.sys_id, _command_name(command),
                extra={"vehicle": self.sys_id, "command": _command_name(command)})

    async def request_streams(self, rates_hz: dict[int, float]) -> list[str]:
        """SET_MESSAGE_INTERVAL for each message id (rate <= 0 stops it); returns the refusals.

        ArduPilot streams nothing by default, so LOCAL_POSITION_NED must be asked for; stopping
        what the ground station never reads saves its decoding (docs/daemon.md).
        """
        refused = []
        for msg_id, hz in rates_hz.items():
            interval_us = -1.0 if hz <= 0 else 1e6 / hz
            try:
                await self.command(mav.MAV_CMD_SET_MESSAGE_INTERVAL, msg_id, interval_us)
            except (CommandRejected, LinkTimeout) as exc:
                refused.append(str(exc))
        return refused

    def request_param(self, name: str) -> None:
        """PARAM_REQUEST_READ by name (the PARAM_VALUE lands in telemetry.params)."""
        self._send(mav.MAVLink_param_request_read_message(self.sys_id, 1, name.encode(), -1))

    def set_param(self, name: str, wire_value: float, param_type: int) -> None:
        """PARAM_SET (the autopilot answers with PARAM_VALUE)."""
        self._send(mav.MAVLink_param_set_message(self.sys_id, 1, name.encode(), wire_value,
                                                 param_type))

    async def arm(self, armed: bool = True) -> None:
        """Arm (retried while the autopilot's refusal can clear by waiting) or disarm (once).

        A ready vehicle can still refuse for a moment: GPS-less ArduCopter sets its pre-arm
        bit a little before its home ("Arm: AHRS: waiting for home", measured). A refusal while
        SYS_STATUS reports no unhealthy sensor is retried every ARM_RETRY_S for ARM_RETRY_FOR_S;
        the last refusal names what the autopilot said about it.
        """
        if not armed:
            await self.command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 0.0)
            return
        deadline, texts_before = self._now_s() + ARM_RETRY_FOR_S, self.telemetry.statustext_count
        while True:
            try:
                await self.command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1.0)
                return
            except CommandRejected as exc:
                reason = self._arming_text(self.telemetry.statustext_count - texts_before)
                if unhealthy_bits(self.telemetry) or self._now_s() + ARM_RETRY_S > deadline:
                    raise CommandRejected(exc.vehicle, exc.command, exc.result, reason) from None
                log.info("vehicle %d: arming refused (%s), retrying", self.sys_id,
                         reason or exc.result)
            await asyncio.sleep(ARM_RETRY_S)

    def _arming_text(self, new: int) -> str:
        """The latest of the last ``new`` STATUSTEXTs about arming ("" if none)."""
        recent = self.telemetry.statustext[-new:] if new > 0 else []
        return next((text for _, text in reversed(recent)
                     if "arm" in text.lower() or "preflight" in text.lower()), "")

    async def set_offboard(self) -> None:
        """PX4 OFFBOARD or ArduPilot GUIDED (setpoints must already be streaming on PX4)."""
        await self.autopilot.set_offboard(self)

    async def set_hold(self) -> None:
        """Hold position in the autopilot's own mode (PX4 Hold, ArduPilot BRAKE)."""
        await self.autopilot.set_hold(self)

    async def land(self) -> None:
        await self.autopilot.land(self)


_HANDLERS: dict[str, Callable[[VehicleLink, mav.MAVLink_message], None]] = {
    "HEARTBEAT": VehicleLink._on_heartbeat,
    "LOCAL_POSITION_NED": VehicleLink._on_local_position,
    "EXTENDED_SYS_STATE": VehicleLink._on_extended_sys_state,
    "STATUSTEXT": VehicleLink._on_statustext,
    "COMMAND_ACK": VehicleLink._on_ack,
    "GPS_GLOBAL_ORIGIN": VehicleLink._on_gps_global_origin,
    "GLOBAL_POSITION_INT": VehicleLink._on_global_position,
    "SYS_STATUS": VehicleLink._on_sys_status,
    "PARAM_VALUE": VehicleLink._on_param_value,
}

DECODED_MSG_IDS: frozenset[int] = frozenset(
    getattr(mav, f"MAVLINK_MSG_ID_{name}") for name in _HANDLERS)
"""The messages a vehicle link reads: the transports decode these and pass the rest on raw."""
