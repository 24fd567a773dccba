"""Autopilot adapters: what each autopilot needs to be told, in which order (docs/autopilots.md).

One class per autopilot owns its mode numbers and command sequences; the link
(:mod:`gcs.io.mavlink.link`) only carries messages. The daemon asks the vehicle's adapter (chosen
from HEARTBEAT.autopilot) to: request the streams it reads, wait until the vehicle is ready to
arm, take off, hold, land and disarm after landing.

Measured on the real autopilots (../shared/tools/*/README.md): ArduCopter ignores velocity
setpoints while landed (takeoff is MAV_CMD_NAV_TAKEOFF in GUIDED, after arming), its LOITER
descends without RC (hold is BRAKE), it streams nothing until asked; PX4 climbs from the ground on
OFFBOARD velocity setpoints (they must stream before the mode switch); both refuse a GCS disarm for
3-7 s after touchdown, until their land detector reports ON_GROUND.
"""

from __future__ import annotations

import asyncio
import logging
import math
import struct
from collections.abc import Callable
from typing import TYPE_CHECKING, ClassVar

from pymavlink.dialects.v20 import common as mav

from gcs.errors import CommandRejected, GcsError, LinkTimeout

if TYPE_CHECKING:
    from gcs.io.mavlink.link import Telemetry, VehicleLink

log = logging.getLogger(__name__)

CUSTOM = mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
PREARM = mav.MAV_SYS_STATUS_PREARM_CHECK
ON_GROUND = mav.MAV_LANDED_STATE_ON_GROUND
IN_AIR = mav.MAV_LANDED_STATE_IN_AIR
#: A position older than this is not "streaming" [s].
POSITION_FRESH_S = 1.0
#: A sensor that SYS_STATUS reports present, enabled and unhealthy this long will not clear by
#: waiting: arming is tried, so the autopilot's own refusal names the problem [s]. (A pre-arm
#: failure alone, e.g. ArduCopter's "Gyros inconsistent" just after boot, is waited out.)
SENSOR_FAULT_S = 10.0
#: Disarm after landing: the land detector needs 3-7 s (measured); retry this often, this long.
DISARM_RETRY_S, DISARM_TIMEOUT_S = 0.5, 20.0
#: Waiting for ON_GROUND before the first disarm try, at most [s].
ON_GROUND_WAIT_S = 10.0


def unhealthy_bits(t: Telemetry) -> int:
    """The sensors SYS_STATUS reports present, enabled and unhealthy, the pre-arm bit aside
    (MAV_SYS_STATUS_SENSOR bits; 0: none)."""
    return int(t.sensors_present & t.sensors_enabled & ~t.sensors_health & ~PREARM)


def unhealthy_sensors(t: Telemetry) -> str:
    """"; unhealthy: GPS, AHRS" for :func:`unhealthy_bits` ("" if none): what an operator
    needs to see while a vehicle will not arm."""
    bits = unhealthy_bits(t)
    names = [entry.name.removeprefix("MAV_SYS_STATUS_").removeprefix("SENSOR_")
             for bit, entry in mav.enums["MAV_SYS_STATUS_SENSOR"].items()
             if bit & bits and bit.bit_count() == 1]
    return f"; unhealthy: {', '.join(names)}" if names else ""


def px4_mode(main: int, sub: int = 0) -> int:
    """PX4 custom_mode: (sub << 24) | (main << 16)."""
    return (sub << 24) | (main << 16)


class Autopilot:
    """Behaviour shared by the MAVLink autopilots; subclasses own the numbers."""

    name: ClassVar[str] = "generic"
    #: SET_MESSAGE_INTERVAL per message id [Hz] (<= 0 stops it). Intervals are per channel and
    #: lost at a reboot: the daemon repeats them when a vehicle's position stops streaming.
    stream_rates_hz: ClassVar[dict[int, float]] = {
        mav.MAVLINK_MSG_ID_LOCAL_POSITION_NED: 30.0,
        mav.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: 5.0,
        mav.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: 5.0,
        mav.MAVLINK_MSG_ID_SYS_STATUS: 2.0,
        mav.MAVLINK_MSG_ID_ATTITUDE: 0.0,
    }
    #: The vehicle climbs to the takeoff altitude on a command (no setpoints until airborne).
    takeoff_by_command: ClassVar[bool] = False
    #: Without a setpoint for this long the autopilot's own offboard-loss failsafe takes over
    #: (PX4 COM_OF_LOSS_T, ArduPilot GUID_TIMEOUT) [s].
    setpoint_loss_s: ClassVar[float] = 1.0
    #: The mission's landing is MAV_CMD_NAV_LAND (no setpoints from then on), not a velocity
    #: descent: ArduCopter's land detector never triggers under GUIDED velocity setpoints
    #: (measured: 350 s on the ground, landed_state never ON_GROUND, disarm refused).
    land_by_command: ClassVar[bool] = False
    #: A GPS-less vehicle given its EKF origin (SET_GPS_GLOBAL_ORIGIN) is given it again every
    #: few seconds while disarmed, not only until GPS_GLOBAL_ORIGIN comes back: ArduCopter's
    #: EKF3 cores can drop an origin set before they initialise, and the vehicle then never
    #: gets a home and refuses to arm ("Arm: AHRS: waiting for home"; measured, 1 boot in 4).
    #: A repeat is a no-op once the origin is valid (EKF3 rejects a second one).
    origin_while_disarmed: ClassVar[bool] = False
    mode_names: ClassVar[dict[int, str]] = {}
    offboard_mode_name: ClassVar[str] = "OFFBOARD"

    # ---- modes ---------------------------------------------------------------------------
    def mode_name(self, custom_mode: int) -> str:
        return self.mode_names.get(custom_mode, f"mode {custom_mode}")

    def in_offboard(self, custom_mode: int) -> bool:
        raise NotImplementedError

    async def set_offboard(self, link: VehicleLink) -> None:
        raise NotImplementedError

    async def set_hold(self, link: VehicleLink) -> None:
        raise NotImplementedError

    async def land(self, link: VehicleLink) -> None:
        await link.command(mav.MAV_CMD_NAV_LAND, 0, 0, 0, math.nan, math.nan, math.nan,
                           math.nan)

    # ---- start ---------------------------------------------------------------------------
    async def request_streams(self, link: VehicleLink) -> list[str]:
        """Ask for every stream the daemon reads; returns the refusals (one line each)."""
        return await link.request_streams(self.stream_rates_hz)

    def not_ready(self, link: VehicleLink, need_origin: bool, sensor_bad_s: float) -> str | None:
        """Why the vehicle cannot arm yet (None: ready). ``sensor_bad_s``: how long SYS_STATUS
        has reported an unhealthy sensor (see SENSOR_FAULT_S)."""
        t = link.telemetry
        if link._now_s() - t.position_t_s > POSITION_FRESH_S:
            return "no local position (LOCAL_POSITION_NED) yet"
        if need_origin and t.origin_geo is None:
            return "no EKF origin (GPS_GLOBAL_ORIGIN) yet"
        if t.sys_status_t_s == -math.inf:
            return "no SYS_STATUS (pre-arm checks) yet"
        if t.sensors_present & PREARM and not t.sensors_health & PREARM \
                and sensor_bad_s < SENSOR_FAULT_S:
            return "pre-arm checks not passed (SYS_STATUS)"
        return None

    async def wait_ready(self, link: VehicleLink, *, need_origin: bool, timeout_s: float,
                         progress: Callable[[str], None]) -> None:
        """Return once the vehicle is ready to arm; a progress line every 5 s while waiting;
        LinkTimeout naming the vehicle and what it still lacks after ``timeout_s``."""
        now = link._now_s
        t0 = now()
        last_ask, last_line, bad_since = -math.inf, t0, None
        reason = self.not_ready(link, need_origin, 0.0)
        while reason is not None:
            t = link.telemetry
            if not unhealthy_bits(t):
                bad_since = None
            elif bad_since is None:
                bad_since = now()
            if need_origin and t.origin_geo is None and now() - last_ask > 2.0:
                last_ask = now()
                await self.request_origin(link)
            if now() - t0 > timeout_s:
                raise LinkTimeout(f"vehicle {link.sys_id}: not ready to arm within "
                                  f"{timeout_s:g} s: {reason}")
            if now() - last_line >= 5.0:
                last_line = now()
                progress(f"vehicle {link.sys_id}: waiting to be ready ({now() - t0:.0f} s): "
                         f"{reason}{unhealthy_sensors(t)}")
            await asyncio.sleep(0.1)
            reason = self.not_ready(link, need_origin,
                                    0.0 if bad_since is None else now() - bad_since)

    async def request_origin(self, link: VehicleLink) -> None:
        """MAV_CMD_REQUEST_MESSAGE(GPS_GLOBAL_ORIGIN); a refusal is not an error (asked again)."""
        try:
            await link.command(mav.MAV_CMD_REQUEST_MESSAGE, mav.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN,
                               retries=0)
        except GcsError as exc:
            log.debug("vehicle %d: %s", link.sys_id, exc)

    # ---- failsafe parameters ----------------------------------------------------------------
    #: name -> (allowed values, value to set, what they mean): the autopilot's own reaction to a
    #: lost daemon must keep it in place (docs/autopilots.md).
    failsafe_params: ClassVar[dict[str, tuple[tuple[float, ...], float, str]]] = {}
    #: Parameters that are floats (the others are integers).
    float_params: ClassVar[frozenset[str]] = frozenset()

    def decode_param(self, wire_value: float, param_type: int) -> float:
        """PARAM_VALUE.param_value -> the value (ArduPilot sends integers as floats)."""
        return wire_value

    def encode_param(self, name: str, value: float) -> tuple[float, int]:
        """The value -> (PARAM_SET.param_value, MAV_PARAM_TYPE)."""
        if name in self.float_params:
            return float(value), mav.MAV_PARAM_TYPE_REAL32
        return float(value), mav.MAV_PARAM_TYPE_INT32

    async def read_param(self, link: VehicleLink, name: str, timeout_s: float = 3.0
                         ) -> float | None:
        """PARAM_REQUEST_READ by name, retried; the value, or None if never answered."""
        link.telemetry.params.pop(name, None)
        deadline = link._now_s() + timeout_s
        while link._now_s() < deadline:
            link.request_param(name)
            for _ in range(5):
                await asyncio.sleep(0.1)
                if name in link.telemetry.params:
                    return self.decode_param(*link.telemetry.params[name])
        return None

    async def write_param(self, link: VehicleLink, name: str, value: float,
                          timeout_s: float = 3.0) -> float | None:
        """PARAM_SET, retried until the PARAM_VALUE echo says ``value``; the value read back."""
        wire, param_type = self.encode_param(name, value)
        deadline = link._now_s() + timeout_s
        got: float | None = None
        while link._now_s() < deadline:
            link.telemetry.params.pop(name, None)
            link.set_param(name, wire, param_type)
            for _ in range(5):
                await asyncio.sleep(0.1)
                if name in link.telemetry.params:
                    got = self.decode_param(*link.telemetry.params[name])
                    if got == value:
                        return got
        return got

    async def check_failsafes(self, link: VehicleLink, set_them: bool) -> list[str]:
        """Read (and with ``set_them`` first set) every failsafe parameter; one line per
        parameter whose value is not allowed, naming vehicle, parameter, value, expectation."""
        problems = []
        for name, (allowed, wanted, meaning) in self.failsafe_params.items():
            value = await self.read_param(link, name)
            if set_them and value not in allowed:
                value = await self.write_param(link, name, wanted)
            if value not in allowed:
                shown = "no answer" if value is None else f"{value:g}"
                problems.append(f"vehicle {link.sys_id}: {self.name} parameter {name} is "
                                f"{shown}, expected {' or '.join(f'{a:g}' for a in allowed)} "
                                f"({meaning})")
        return problems

    # ---- flight --------------------------------------------------------------------------
    async def takeoff(self, link: VehicleLink, alt_m: float) -> None:
        """Arm in the offboard mode and start the climb to ``alt_m`` above home [m]."""
        raise NotImplementedError

    async def disarm_landed(self, link: VehicleLink, timeout_s: float = DISARM_TIMEOUT_S) -> None:
        """After touchdown: wait for landed_state ON_GROUND (if reported), then disarm, retried
        until accepted (or the autopilot disarmed itself: PX4 does after COM_DISARM_LAND), and
        return once the heartbeat says disarmed. The ACK comes first (PX4's heartbeat up to 1 s
        later): a takeoff right after would see the stale armed flag and not arm.

        Raises CommandRejected / LinkTimeout after ``timeout_s``.
        """
        now, t = link._now_s, link.telemetry
        t0 = now()
        while t.armed and t.landed_state is not None and t.landed_state != ON_GROUND \
                and now() - t0 < ON_GROUND_WAIT_S:
            await asyncio.sleep(0.05)
        last: GcsError | None = None
        while t.armed:
            if now() - t0 > timeout_s:
                raise last or LinkTimeout(f"vehicle {link.sys_id}: still armed {timeout_s:g} s "
                                          "after landing")
            try:
                await link.command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 0.0, retries=1)
            except (CommandRejected, LinkTimeout) as exc:
                last = exc
                await asyncio.sleep(DISARM_RETRY_S)
                continue
            while t.armed and now() - t0 <= timeout_s:
                await asyncio.sleep(0.05)


class ArduPilot(Autopilot):
    """ArduCopter 4.x: GUIDED, MAV_CMD_NAV_TAKEOFF, BRAKE to hold (LOITER sinks without RC)."""

    name = "ArduPilot"
    GUIDED, LOITER, LAND, BRAKE = 4, 5, 9, 17
    mode_names: ClassVar[dict[int, str]] = {
        0: "STABILIZE", 1: "ACRO", 2: "ALT_HOLD", 3: "AUTO", 4: "GUIDED", 5: "LOITER", 6: "RTL",
        7: "CIRCLE", 9: "LAND", 16: "POSHOLD", 17: "BRAKE", 21: "SMART_RTL"}
    offboard_mode_name = "GUIDED"
    takeoff_by_command = True
    land_by_command = True
    origin_while_disarmed = True
    setpoint_loss_s = 3.0

    failsafe_params: ClassVar[dict[str, tuple[tuple[float, ...], float, str]]] = {
        "FS_GCS_ENABLE": ((5.0, 7.0), 5.0, "GCS failsafe: 5 Land, 7 Brake or Land; 0 leaves it "
                                           "hovering in GUIDED forever, 1-4 fly it home"),
        "GUID_TIMEOUT": ((1.0, 2.0, 3.0), 3.0, "GUIDED setpoint timeout [s], then it stops"),
    }
    float_params = frozenset({"GUID_TIMEOUT"})

    def in_offboard(self, custom_mode: int) -> bool:
        return custom_mode == self.GUIDED

    async def set_offboard(self, link: VehicleLink) -> None:
        await link.command(mav.MAV_CMD_DO_SET_MODE, CUSTOM, self.GUIDED)

    async def set_hold(self, link: VehicleLink) -> None:
        await link.command(mav.MAV_CMD_DO_SET_MODE, CUSTOM, self.BRAKE)

    async def takeoff(self, link: VehicleLink, alt_m: float) -> None:
        if not self.in_offboard(link.telemetry.custom_mode):
            await self.set_offboard(link)
        if not link.telemetry.armed:
            await link.arm(True)
        # param7: altitude above home [m] (ArduPilot); velocity setpoints are ignored on the
        # ground, so the daemon sends none until landed_state is IN_AIR.
        await link.command(mav.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, float(alt_m))


class PX4(Autopilot):
    """PX4 1.1x: OFFBOARD (setpoints streaming first), climbs on velocity, Hold = AUTO.LOITER."""

    name = "PX4"
    OFFBOARD, HOLD = px4_mode(6), px4_mode(4, 3)
    mode_names: ClassVar[dict[int, str]] = {
        px4_mode(1): "MANUAL", px4_mode(2): "ALTCTL", px4_mode(3): "POSCTL",
        px4_mode(6): "OFFBOARD", px4_mode(4, 1): "AUTO.READY", px4_mode(4, 2): "AUTO.TAKEOFF",
        px4_mode(4, 3): "AUTO.LOITER", px4_mode(4, 4): "AUTO.MISSION", px4_mode(4, 5): "AUTO.RTL",
        px4_mode(4, 6): "AUTO.LAND"}

    failsafe_params: ClassVar[dict[str, tuple[tuple[float, ...], float, str]]] = {
        "COM_OBL_RC_ACT": ((4.0, 5.0), 5.0, "offboard loss: 4 Land, 5 Hold; the default "
                                            "falls back to RTL without RC"),
        "COM_OF_LOSS_T": ((0.5, 1.0), 1.0, "offboard loss timeout [s]"),
    }
    float_params = frozenset({"COM_OF_LOSS_T"})

    def decode_param(self, wire_value: float, param_type: int) -> float:
        """PX4 sends integers bytewise: the float's four bytes are the int32's."""
        if param_type == mav.MAV_PARAM_TYPE_REAL32:
            return wire_value
        return float(struct.unpack("<i", struct.pack("<f", wire_value))[0])

    def encode_param(self, name: str, value: float) -> tuple[float, int]:
        if name in self.float_params:
            return float(value), mav.MAV_PARAM_TYPE_REAL32
        return struct.unpack("<f", struct.pack("<i", round(value)))[0], mav.MAV_PARAM_TYPE_INT32

    def in_offboard(self, custom_mode: int) -> bool:
        return (custom_mode & 0xFFFF0000) == self.OFFBOARD

    def not_ready(self, link: VehicleLink, need_origin: bool, sensor_bad_s: float) -> str | None:
        """As the base, and: PX4 (this build) reports SYS_STATUS sensors_present = 0, so the
        pre-arm health bit is required as such; and its HEARTBEAT must say STANDBY (it boots
        UNINIT and refuses to arm, "Preflight Fail: heading estimate not stable", until then)."""
        reason = super().not_ready(link, need_origin, sensor_bad_s)
        if reason is not None:
            return reason
        t = link.telemetry
        if not t.armed and t.system_status < mav.MAV_STATE_STANDBY:
            return "not in STANDBY yet (HEARTBEAT system_status)"
        if not t.sensors_health & PREARM and sensor_bad_s < SENSOR_FAULT_S:
            return "pre-arm checks not passed (SYS_STATUS)"
        return None

    def mode_name(self, custom_mode: int) -> str:
        return self.mode_names.get(custom_mode & 0xFFFF0000, f"mode {custom_mode:#x}")

    async def set_offboard(self, link: VehicleLink) -> None:
        await link.command(mav.MAV_CMD_DO_SET_MODE, CUSTOM, 6, 0)

    async def set_hold(self, link: VehicleLink) -> None:
        await link.command(mav.MAV_CMD_DO_SET_MODE, CUSTOM, 4, 3)

    async def takeoff(self, link: VehicleLink, alt_m: float) -> None:
        # The daemon streams setpoints to every vehicle on the ground (zero velocity), so
        # OFFBOARD is accepted; the climb is the mission's velocity setpoints.
        if not self.in_offboard(link.telemetry.custom_mode):
            await self.set_offboard(link)
        if not link.telemetry.armed:
            await link.arm(True)


_ADAPTERS: dict[int | None, Autopilot] = {mav.MAV_AUTOPILOT_ARDUPILOTMEGA: ArduPilot()}
_DEFAULT = PX4()   # PX4 and the generic autopilots (MAVSDK decodes them all as PX4)


def adapter_for(autopilot: int | None) -> Autopilot:
    """The adapter for HEARTBEAT.autopilot (PX4's for anything but ArduPilot)."""
    return _ADAPTERS.get(autopilot, _DEFAULT)
