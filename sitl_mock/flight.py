"""Flight logic of one vehicle: modes, arming, takeoff/land, setpoints, failsafes, guidance.

Pure: no MAVLink framing, no sockets, no clock (time enters as ``t_s``). vehicle.py turns
MAVLink messages into calls here; fleet.py flies the :attr:`Flight.guidance` row. Results are
MAV_RESULT codes so the caller can ack them unchanged.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pymavlink.dialects.v20 import common as mav

from sitl_mock.battery import Battery
from sitl_mock.flavour import PX4_OBL_ACTIONS, Behaviour, Flavour, Mode, Realism
from sitl_mock.fleet import GUIDANCE_WIDTH, KP_XY_1_S, KP_Z_1_S

NAN = math.nan
ACCEPTED = mav.MAV_RESULT_ACCEPTED
TAKEOFF_TOL_M = 0.1
"""Takeoff is complete within this of the target altitude [m]."""
RTL_ARRIVE_M = 0.3
"""RTL starts its descent within this horizontal distance of home [m]."""
RTL_CLIMB_TOL_M = 0.3
"""Realistic RTL turns home within this of its return altitude [m]."""
RTL_FAST_DOWN_M_S = 1.5
"""Realistic RTL descent rate above RTL_SLOW_BELOW_M (PX4 MPC_Z_V_AUTO_DN) [m/s]."""
RTL_SLOW_BELOW_M = 2.0
"""Below this height above home RTL descends at the landing speed [m]."""
SEV_INFO, SEV_WARNING, SEV_CRITICAL = (mav.MAV_SEVERITY_INFO, mav.MAV_SEVERITY_WARNING,
                                       mav.MAV_SEVERITY_CRITICAL)


@dataclass(slots=True)
class FlightStats:
    """Counters of failsafe and setpoint events."""

    setpoints: int = 0
    offboard_losses: int = 0
    """PX4: offboard setpoints older than COM_OF_LOSS_T, failsafe action taken."""
    guided_timeouts: int = 0
    """ArduPilot: no GUIDED target for GUID_TIMEOUT, vehicle stopped."""
    auto_disarms: int = 0
    battery_failsafes: int = 0
    health_failsafes: int = 0


class Flight:
    """State machine of one vehicle. Reads ``params`` (a dict shared with vehicle.py) live."""

    def __init__(self, flavour: Flavour, params: dict[str, float],
                 start_ned_m: tuple[float, float, float], real: Realism | None = None,
                 rng: np.random.Generator | None = None) -> None:
        self.flavour = flavour
        self.params = params
        self.real = real
        """Measured behaviour of the real autopilot, or None (--ideal: instant vehicle)."""
        self.rng = rng if rng is not None else np.random.default_rng(0)
        self.stats = FlightStats()
        self.pos = list(start_ned_m)
        self.vel = [0.0, 0.0, 0.0]
        self.yaw_rad = 0.0
        self.on_ground = start_ned_m[2] >= 0.0
        self.armed = not self.on_ground
        self.was_airborne = self.armed
        self.ground_since_s: float | None = None
        self.landed = self.on_ground
        """Realistic: the land detector's verdict (lags touchdown by Realism.land_detect_s)."""
        self.touchdown_s: float | None = None
        self._detect_after_s = 0.0
        self._disarm_after_s = math.inf
        self.not_ready: str | None = None
        """Realistic: why the estimator / prearm checks do not allow arming yet (vehicle.py)."""
        self.has_position = True
        """Realistic: the estimator has an origin (modes needing position are allowed)."""
        self.arm_s = -math.inf
        self._climb_limit = NAN
        self._ramp_from_s: float | None = None
        self._rtl_phase = ""
        self._rtl_down = 0.0
        self._prflt_extra_s = real.prflt_extra_s.draw(self.rng) if real else 0.0
        self.home_amsl_m = 0.0
        """Ground altitude at down = 0 [m AMSL] (vehicle.py sets it; RTL texts)."""
        self.home_ned = [start_ned_m[0], start_ned_m[1], 0.0 if self.armed else start_ned_m[2]]
        self.home_version = 0
        """Incremented whenever home moves (vehicle.py then sends HOME_POSITION)."""
        self.battery = Battery()
        self.faults: set[str] = set()
        self.failsafe: str | None = None
        """Reason of an active forced landing ("battery", "health"); blocks other modes."""
        self.events: list[tuple[int, str]] = []
        """(severity, text) for STATUSTEXT, drained by vehicle.py."""
        self.mode_version = 0
        self._battery_warned = False
        self._sp = idle_setpoint()
        self.sp_t_s = -math.inf
        self._sp_stopped = False
        self._takeoff_down = 0.0
        self._guided_takeoff = False
        self._rtl_landing = False
        self._last_t = 0.0
        self.hold_ned = self._stop_point()
        air_mode = (real.air_start_mode if real else "") or flavour.hold_mode
        self.mode = flavour.mode(air_mode if self.armed else flavour.boot_mode)
        self.guidance = self._compute_guidance()

    # ---------------------------------------------------------------- helpers
    def _p(self, name: str, default: float = 0.0) -> float:
        return self.params.get(name, default)

    def _say(self, severity: int, text: str) -> None:
        self.events.append((severity, text))

    def _reject(self, text: str, key: str = "") -> tuple[int, str]:
        """Refuse; realistic vehicles say ``texts[key]`` instead ('' = nothing) when key given."""
        if self.real and key:
            text = self.real.texts[key]
        if text:
            self._say(SEV_WARNING, text)
        return self.flavour.reject, text

    def _text(self, key: str, ideal: str, severity: int = SEV_INFO) -> None:
        """Say the realistic text for ``key`` (if any) or the --ideal one."""
        text = self.real.texts[key] if self.real else ideal
        if text:
            self._say(severity, text)

    def _stop_point(self) -> list[float]:
        """Where a P-controlled stop from the current velocity ends (velocity stays continuous)."""
        if self.on_ground:
            return [self.pos[0], self.pos[1], max(self.pos[2], 0.0)]
        return [self.pos[0] + self.vel[0] / KP_XY_1_S, self.pos[1] + self.vel[1] / KP_XY_1_S,
                min(self.pos[2] + self.vel[2] / KP_Z_1_S, 0.0)]

    @property
    def behaviour(self) -> Behaviour:
        """What the current mode does (realistic ArduPilot pilot modes sink without RC)."""
        if self.real and self.mode.name in self.real.descend_modes:
            return Behaviour.DESCEND
        return self.mode.behaviour

    @property
    def grounded(self) -> bool:
        """On the ground as the autopilot believes it (realistic: the land detector)."""
        return self.landed if self.real else self.on_ground

    @property
    def loss_timeout_s(self) -> float:
        """Setpoint-loss timeout of this flavour [s]."""
        return self._p("COM_OF_LOSS_T", 1.0) if self.flavour.name == "px4" else \
            self._p("GUID_TIMEOUT", 3.0)

    def landed_state(self) -> int:
        """MAV_LANDED_STATE for EXTENDED_SYS_STATE."""
        climbing = self.armed and (self.behaviour is Behaviour.TAKEOFF or self._guided_takeoff)
        if self.grounded:
            return mav.MAV_LANDED_STATE_TAKEOFF if climbing else mav.MAV_LANDED_STATE_ON_GROUND
        if climbing:
            return mav.MAV_LANDED_STATE_TAKEOFF
        if self.behaviour is Behaviour.LAND or self._rtl_landing:
            return mav.MAV_LANDED_STATE_LANDING
        return mav.MAV_LANDED_STATE_IN_AIR

    def armable_reason(self) -> str | None:
        """Why arming would be refused now, or None."""
        if self.not_ready:
            return self.not_ready
        if self.faults:
            return f"Preflight Fail: {sorted(self.faults)[0]} sensor fault"
        if self._battery_low(critical=True):
            return "Preflight Fail: battery low"
        if not self.mode.armable:
            return f"Arming denied: mode {self.mode.name} not armable"
        if self.real and self.mode.name in self.real.needs_rc:
            return "Arming denied: Resolve system health failures first"
        if self.behaviour is Behaviour.OFFBOARD and self.flavour.name == "px4" \
                and not self._setpoint_fresh(self._last_t):
            return "Arming denied: no offboard signal"
        return None

    def _setpoint_fresh(self, t_s: float) -> bool:
        return t_s - self.sp_t_s <= self.loss_timeout_s

    # ------------------------------------------------------------- transitions
    def _enter(self, mode: Mode, t_s: float) -> None:
        self.mode = mode
        self.mode_version += 1
        self.hold_ned = self._stop_point()
        # ArduPilot drops targets sent before GUIDED was entered; PX4 needs them to enter.
        self._sp_stopped = self.flavour.name != "px4"
        self._guided_takeoff = False
        self._rtl_landing = False
        self._rtl_phase = ""
        if mode.behaviour is Behaviour.TAKEOFF:
            self._takeoff_down = self.home_ned[2] - self._p("MIS_TAKEOFF_ALT", 2.5)
        if mode.behaviour is Behaviour.RTL and self.flavour.name == "px4":
            self._start_px4_rtl()
        if mode.behaviour is Behaviour.LAND and self.armed:
            self._text("land", "")
        self.guidance = self._compute_guidance()

    def request_mode(self, mode: Mode | None, t_s: float) -> tuple[int, str | None]:
        """Switch to ``mode`` (None: unknown mode) following the flavour's rules."""
        self._last_t = t_s
        if mode is None:
            return self._reject("Mode change rejected: unknown or unsupported mode")
        if mode is self.mode:
            return ACCEPTED, None
        if self.failsafe and mode.behaviour is not Behaviour.LAND:
            return self._reject(f"Mode change denied: {self.failsafe} failsafe active")
        if mode.behaviour is Behaviour.OFFBOARD and self.flavour.name == "px4" \
                and not self._setpoint_fresh(t_s):
            return self._reject("Switching to Offboard is currently not available")
        if not self.has_position and mode.behaviour in (Behaviour.OFFBOARD, Behaviour.TAKEOFF,
                                                        Behaviour.RTL):
            return self._reject(f"Mode change to {mode.name} failed: requires position")
        self._enter(mode, t_s)
        return ACCEPTED, None

    def arm(self, t_s: float, force: bool = False) -> tuple[int, str | None]:
        """Arm (ACCEPTED when already armed)."""
        self._last_t = t_s
        if self.armed:
            return ACCEPTED, None
        reason = None if force else self.armable_reason()
        if reason:
            return self._reject(reason)
        self.armed, self.was_airborne = True, False
        self.arm_s = t_s
        self.ground_since_s = t_s if self.grounded else None
        self.home_ned = [self.pos[0], self.pos[1], max(self.pos[2], 0.0)] if self.on_ground \
            else self.home_ned
        self.home_version += 1
        self.hold_ned = self._stop_point()
        if self.behaviour is Behaviour.TAKEOFF:
            self._takeoff_down = self.home_ned[2] - self._p("MIS_TAKEOFF_ALT", 2.5)
        self.mode_version += 1
        self._ramp_from_s = None  # realistic PX4 on the ground: spool up, then ramp
        self._climb_limit = 0.0 if self.real and self.real.spool_s and self.grounded else NAN
        self.guidance = self._compute_guidance()
        self._text("armed", "Armed")
        return ACCEPTED, None

    def disarm(self, t_s: float, force: bool = False, reason: str = "",
               key: str = "disarmed") -> tuple[int, str | None]:
        """Disarm; refused in the air unless forced (then the vehicle falls). Realistic: refused
        until the land detector has triggered (Realism.land_detect_s after touchdown)."""
        self._last_t = t_s
        if not self.armed:
            return ACCEPTED, None
        if not self.grounded and not force and not self._may_disarm(t_s):
            return self._reject("Disarming denied: not landed", "deny_disarm")
        self.armed = False
        if self.real and self.on_ground:
            self.landed = True  # disarmed on the ground: the land detector says landed at once
        self.failsafe = None
        self._guided_takeoff = False
        self._rtl_phase = ""
        self.mode_version += 1
        self.guidance = self._compute_guidance()
        self._text(key, f"Disarmed{reason}")
        return ACCEPTED, None

    def takeoff(self, alt_rel_m: float | None, t_s: float) -> tuple[int, str | None]:
        """NAV_TAKEOFF. PX4: switch to TAKEOFF (climb once armed); ArduPilot: GUIDED + armed."""
        self._last_t = t_s
        if self.failsafe:
            return self._reject(f"Takeoff denied: {self.failsafe} failsafe active")
        if self.flavour.takeoff_mode is not None:  # PX4
            result = self.request_mode(self.flavour.mode(self.flavour.takeoff_mode), t_s)
            if result[0] == ACCEPTED:
                alt = self._p("MIS_TAKEOFF_ALT", 2.5) if alt_rel_m is None else alt_rel_m
                self._takeoff_down = self.home_ned[2] - alt
                self.guidance = self._compute_guidance()
            return result
        if self.behaviour is not Behaviour.OFFBOARD:
            return self._reject("Takeoff: mode must be GUIDED", "deny_takeoff")
        if not self.armed:
            return self._reject("Takeoff: motors not armed", "deny_takeoff")
        if not self.grounded:
            return self._reject("Takeoff: already flying", "deny_takeoff")
        if alt_rel_m is None or not alt_rel_m > 0.0:
            return self._reject("Takeoff: altitude must be > 0", "deny_takeoff")
        self._takeoff_down = self.home_ned[2] - alt_rel_m
        self._guided_takeoff = True
        self.guidance = self._compute_guidance()
        return ACCEPTED, None

    def setpoint(self, vel_ned: list[float], acc_ned: list[float], yaw_rad: float,
                 yaw_rate_rad_s: float, t_s: float, rx_t_s: float | None = None) -> None:
        """A velocity/acceleration target (NaN entries unused); acts in OFFBOARD/GUIDED only.
        ``rx_t_s``: when it was received, if earlier (realistic transport delay)."""
        self._last_t = t_s
        self._sp = [NAN, NAN, NAN, *vel_ned, *acc_ned, yaw_rad, yaw_rate_rad_s, NAN]
        from_rx = rx_t_s is not None and self.real is not None and self.real.loss_from_receipt
        self.sp_t_s = rx_t_s if from_rx and rx_t_s is not None else t_s
        self.stats.setpoints += 1
        if self.behaviour is Behaviour.OFFBOARD:
            self._sp_stopped = False
            self._guided_takeoff = False
            self.guidance = self._compute_guidance()

    def inject_fault(self, sensor: str, t_s: float) -> None:
        """A sensor fails: in the air land then disarm, on the ground disarm; arming refused."""
        self._last_t = t_s
        self.faults.add(sensor)
        self._say(SEV_CRITICAL, f"Sensor failure: {sensor}")
        self.stats.health_failsafes += 1
        if self.armed and self.on_ground:
            self.disarm(t_s, force=True, reason=" (sensor failure)", key="disarmed_idle")
        elif self.armed:
            self._failsafe_mode("health", self.flavour.land_mode, t_s)

    def _failsafe_mode(self, reason: str, mode_name: str, t_s: float) -> None:
        self.failsafe = reason
        self._enter(self.flavour.mode(mode_name), t_s)
        self._say(SEV_CRITICAL, f"Failsafe: {reason}, switching to {mode_name}")

    # ------------------------------------------------------------------ update
    def update(self, t_s: float, dt_s: float, pos: list[float], vel: list[float], yaw_rad: float,
               on_ground: bool, thrust_ratio: float) -> None:
        """Take the new kinematics and run timers and failsafes."""
        self._last_t = t_s
        self.pos, self.vel, self.yaw_rad, self.on_ground = pos, vel, yaw_rad, on_ground
        self.battery.step(thrust_ratio, self.armed, on_ground, dt_s)
        changed = self._land_detector(t_s)
        if not self.armed:
            return
        if not self.grounded:
            self.was_airborne, self.ground_since_s = True, None
        elif self.ground_since_s is None:
            self.ground_since_s = t_s
        if self._auto_disarm(t_s):
            return
        changed = self._update_climb_limit(t_s) or changed
        behaviour = self.behaviour
        if self.real and behaviour is Behaviour.LAND:
            changed = True  # descent rate depends on height
        if behaviour is Behaviour.TAKEOFF or self._guided_takeoff:
            changed = self._check_takeoff_done(t_s) or changed
        elif behaviour is Behaviour.OFFBOARD:
            changed = self._check_setpoint_loss(t_s) or changed
        elif behaviour is Behaviour.RTL and self._rtl_phase:
            changed = self._px4_rtl_progress() or changed
        elif behaviour is Behaviour.RTL and not self._rtl_landing:
            dn, de = self.pos[0] - self.home_ned[0], self.pos[1] - self.home_ned[1]
            if dn * dn + de * de < RTL_ARRIVE_M ** 2:
                self._rtl_landing = changed = True
        changed = self._check_battery(t_s) or changed
        if changed:
            self.guidance = self._compute_guidance()

    # ------------------------------------------------ realistic hooks (real_flight.py)
    def _start_px4_rtl(self) -> None:
        """Realistic PX4 RTL set-up (RealFlight)."""

    def _land_detector(self, t_s: float) -> bool:
        """Realistic land detector (RealFlight); True when its verdict changed."""
        return False

    def _may_disarm(self, t_s: float) -> bool:
        """Realistic: a GCS disarm accepted before the land detector's verdict (RealFlight)."""
        return False

    def _update_climb_limit(self, t_s: float) -> bool:
        """Realistic PX4 takeoff ramp (RealFlight); True when it changed."""
        return False

    def _px4_rtl_progress(self) -> bool:
        """Realistic PX4 RTL phases (RealFlight); True on a change."""
        return False

    def _auto_disarm(self, t_s: float) -> bool:
        if self.ground_since_s is None:
            return False
        if self.flavour.name == "px4":
            delay = self._p("COM_DISARM_LAND" if self.was_airborne else "COM_DISARM_PRFLT")
            if delay > 0 and not self.was_airborne:
                delay += self._prflt_extra_s
        else:
            delay = self._p("DISARM_DELAY")
            if self.real and self.real.disarm_on_land_mode and self.was_airborne \
                    and self.behaviour is Behaviour.LAND:
                delay = 1e-9  # ArduCopter LAND disarms as soon as it is landed
        if delay <= 0 or t_s - self.ground_since_s < delay:
            return False
        self.stats.auto_disarms += 1
        self.disarm(t_s, reason=" (landed)" if self.was_airborne else " (idle on ground)",
                    key="disarmed_land" if self.was_airborne else "disarmed_idle")
        return True

    def _check_takeoff_done(self, t_s: float) -> bool:
        if abs(self.pos[2] - self._takeoff_down) > TAKEOFF_TOL_M:
            return False
        if not self.real:
            self._say(SEV_INFO, "Takeoff complete")
        if self._guided_takeoff:
            self._guided_takeoff = False
            self.hold_ned = [self.pos[0], self.pos[1], self._takeoff_down]
            return True
        self._enter(self.flavour.mode(self.flavour.hold_mode), t_s)
        self.hold_ned = [self.pos[0], self.pos[1], self._takeoff_down]
        return True

    def _check_setpoint_loss(self, t_s: float) -> bool:
        if t_s - self.sp_t_s <= self.loss_timeout_s:
            return False
        if self.flavour.name == "px4" and self.real:
            self.stats.offboard_losses += 1
            action = int(self._p("COM_OBL_RC_ACT"))
            self._text("failsafe", "", SEV_CRITICAL)
            if action in PX4_OBL_ACTIONS:
                self._enter(self.flavour.mode(PX4_OBL_ACTIONS[action]), t_s)
            else:  # 6 terminate, 7 disarm: motors off
                self.disarm(t_s, force=True)
            return True
        if self.flavour.name == "px4":
            self.stats.offboard_losses += 1
            action = int(self._p("COM_OBL_RC_ACT"))
            name = {2: "RTL", 3: "RTL", 4: "LAND"}.get(action, self.flavour.hold_mode)
            self._enter(self.flavour.mode(name), t_s)
            self._say(SEV_CRITICAL, f"Failsafe: offboard lost, switching to {name}")
            return True
        if self._sp_stopped:
            return False
        self._sp_stopped = True  # ArduPilot: stop, stay GUIDED
        self.hold_ned = self._stop_point()
        self.stats.guided_timeouts += 1
        return True

    def _battery_low(self, critical: bool) -> bool:
        b = self.battery
        if self.flavour.name == "px4":
            return b.remaining < self._p("BAT_CRIT_THR" if critical else "BAT_LOW_THR")
        return b.remaining_mah < self._p("BATT_LOW_MAH")

    def _check_battery(self, t_s: float) -> bool:
        if not self._battery_warned and self._battery_low(critical=False):
            self._battery_warned = True
            self._say(SEV_WARNING, f"Low battery: {100 * self.battery.remaining:.0f}% remaining")
        if self.failsafe or self.on_ground or not self._battery_low(critical=True):
            return False
        px4 = self.flavour.name == "px4"
        action = int(self._p("COM_LOW_BAT_ACT" if px4 else "BATT_FS_LOW_ACT"))
        land, rtl = (2, 3) if px4 else (1, 2)
        if action not in (land, rtl):
            return False
        self.stats.battery_failsafes += 1
        emergency = px4 and self.battery.remaining < 0.05
        name = self.flavour.rtl_mode if action == rtl and not emergency else self.flavour.land_mode
        self._failsafe_mode("battery", name, t_s)
        return True

    # ---------------------------------------------------------------- guidance
    def _compute_guidance(self) -> list[float]:
        row = [NAN] * GUIDANCE_WIDTH
        if not self.armed:
            return row
        b, hold = self.behaviour, self.hold_ned
        if b is Behaviour.TAKEOFF or self._guided_takeoff:
            row[0:3] = [hold[0], hold[1], self._takeoff_down]
        elif b is Behaviour.LAND or (b is Behaviour.RTL and self._rtl_landing):
            if self._rtl_landing:
                hold = self.home_ned
            speed = self._p("MPC_LAND_SPEED", 0.7) if self.flavour.name == "px4" else \
                self._p("LAND_SPEED", 50.0) / 100.0
            height = self.home_ned[2] - self.pos[2]
            if self._rtl_phase and height > RTL_SLOW_BELOW_M:
                speed = RTL_FAST_DOWN_M_S
            if self.real and self.flavour.name == "px4" and height < self._p("MPC_LAND_ALT3"):
                speed = self._p("MPC_LAND_CRWL", speed)  # crawl over the last metre
            row[0:2] = hold[0:2]
            row[5] = speed
        elif b is Behaviour.RTL and self._rtl_phase == "climb":
            row[0:3] = [hold[0], hold[1], self._rtl_down]
        elif b is Behaviour.RTL:
            row[0:3] = [self.home_ned[0], self.home_ned[1],
                        self._rtl_down if self._rtl_phase else hold[2]]
        elif b is Behaviour.DESCEND:
            row[0:2] = hold[0:2]
            row[5] = self.real.descend_m_s if self.real else 0.0
        elif b is Behaviour.OFFBOARD and self.real and self.flavour.name == "ardupilot" \
                and self.landed:
            row[0:3] = [self.pos[0], self.pos[1], 0.0]  # GUIDED on the ground: needs a takeoff
        elif b is Behaviour.OFFBOARD and not self._sp_stopped:
            row = list(self._sp)
        else:
            row[0:3] = hold
        row[11] = self._climb_limit
        return row


def idle_setpoint() -> list[float]:
    """Guidance row commanding nothing."""
    return [NAN] * GUIDANCE_WIDTH
