"""Autopilot flavours: what differs between the PX4 and the ArduCopter emulation. Pure tables.

Every flavour mode maps to one flavour-independent :class:`Behaviour` that vehicle.py flies.
Numbers follow ../shared/MAVLINK_VEHICLE.md (PX4 custom_mode = sub << 24 | main << 16;
ArduCopter custom_mode = mode number).
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

import numpy as np
from pymavlink.dialects.v20 import common as mav

from drca_common.dynamics import GRAVITY_M_S2, QuadParams


class Behaviour(enum.Enum):
    """What the vehicle does in a mode, independent of the flavour."""

    HOLD = "hold"          # hold the position where the mode was entered
    DESCEND = "descend"    # no RC throttle: hold horizontally, sink at the pilot's descent rate
    OFFBOARD = "offboard"  # follow streamed setpoints (PX4 OFFBOARD, ArduPilot GUIDED)
    TAKEOFF = "takeoff"    # climb to the takeoff altitude, then hold
    LAND = "land"          # descend and touch down, then auto-disarm
    RTL = "rtl"            # fly home at the current altitude, then land


@dataclass(frozen=True, slots=True)
class Mode:
    """One selectable flight mode."""

    name: str
    """mavutil's name for it (flightmode string)."""
    custom_mode: int
    """HEARTBEAT.custom_mode."""
    behaviour: Behaviour
    base_flags: int
    """MAV_MODE_FLAG bits added to HEARTBEAT.base_mode in this mode."""
    armable: bool = True


_AUTO = (mav.MAV_MODE_FLAG_AUTO_ENABLED | mav.MAV_MODE_FLAG_GUIDED_ENABLED
         | mav.MAV_MODE_FLAG_STABILIZE_ENABLED)
_MANUAL = mav.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED | mav.MAV_MODE_FLAG_STABILIZE_ENABLED
_GUIDED = mav.MAV_MODE_FLAG_GUIDED_ENABLED | mav.MAV_MODE_FLAG_STABILIZE_ENABLED


def px4_custom_mode(main: int, sub: int = 0) -> int:
    """PX4 custom_mode from main and sub mode."""
    return (sub << 24) | (main << 16)


def _float_param(value: float, default: int = 0) -> int:
    """An integer command parameter; NaN (MAVSDK's 'unset' on PX4) gives the default."""
    return int(value) if math.isfinite(value) else default


@dataclass(frozen=True, slots=True)
class Flavour:
    """Everything flavour-specific."""

    name: str
    autopilot: int
    """HEARTBEAT.autopilot (MAV_AUTOPILOT)."""
    modes: tuple[Mode, ...]
    boot_mode: str
    hold_mode: str
    """Mode entered after takeoff, on offboard stop-like failsafes and for airborne starts."""
    offboard_mode: str
    takeoff_mode: str | None
    """Mode NAV_TAKEOFF switches to (None: stay in the current mode, ArduPilot GUIDED)."""
    land_mode: str
    rtl_mode: str
    reject: int
    """MAV_RESULT for refused arm/mode/takeoff (PX4 TEMPORARILY_REJECTED, ArduPilot FAILED)."""
    params: tuple[tuple[str, float], ...]
    """Parameter defaults, in PARAM_REQUEST_LIST order."""
    sw_version: int
    """AUTOPILOT_VERSION.flight_sw_version."""

    def mode(self, name: str) -> Mode:
        """Mode by name (KeyError if unknown)."""
        return _index(self)[0][name]

    def by_custom(self, custom_mode: int) -> Mode | None:
        """Mode by HEARTBEAT.custom_mode, or None."""
        return _index(self)[1].get(custom_mode)

    def decode_set_mode(self, p1: float, p2: float, p3: float) -> int | None:
        """custom_mode requested by DO_SET_MODE / SET_MODE params, or None if not custom."""
        if not _float_param(p1) & mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            return None
        if self.name == "px4":
            return px4_custom_mode(_float_param(p2), _float_param(p3))
        return _float_param(p2)


_INDEX: dict[str, tuple[dict[str, Mode], dict[int, Mode]]] = {}


def _index(f: Flavour) -> tuple[dict[str, Mode], dict[int, Mode]]:
    if f.name not in _INDEX:
        _INDEX[f.name] = ({m.name: m for m in f.modes}, {m.custom_mode: m for m in f.modes})
    return _INDEX[f.name]


def _version(major: int, minor: int, patch: int) -> int:
    return (major << 24) | (minor << 16) | (patch << 8) | 255  # 255: FIRMWARE_VERSION_TYPE_OFFICIAL


B = Behaviour
PX4 = Flavour(
    name="px4",
    autopilot=mav.MAV_AUTOPILOT_PX4,
    modes=(
        # No RC in the mock: the stick modes hold position (as with centred sticks).
        Mode("ALTCTL", px4_custom_mode(2), B.HOLD, _MANUAL),
        Mode("POSCTL", px4_custom_mode(3), B.HOLD, _MANUAL),
        Mode("OFFBOARD", px4_custom_mode(6), B.OFFBOARD, _AUTO),
        Mode("TAKEOFF", px4_custom_mode(4, 2), B.TAKEOFF, _AUTO),
        Mode("LOITER", px4_custom_mode(4, 3), B.HOLD, _AUTO),
        Mode("RTL", px4_custom_mode(4, 5), B.RTL, _AUTO),
        Mode("LAND", px4_custom_mode(4, 6), B.LAND, _AUTO),
    ),
    boot_mode="LOITER", hold_mode="LOITER", offboard_mode="OFFBOARD", takeoff_mode="TAKEOFF",
    land_mode="LAND", rtl_mode="RTL",
    reject=mav.MAV_RESULT_TEMPORARILY_REJECTED,
    params=(
        ("COM_OF_LOSS_T", 1.0),      # offboard setpoint loss timeout [s]
        ("COM_OBL_RC_ACT", 0.0),     # loss action: 0,1,5 hold (no RC), 2,3 RTL, 4 land
        ("COM_DISARM_LAND", 2.0),    # auto-disarm after landing [s], <= 0 off
        ("COM_DISARM_PRFLT", 10.0),  # auto-disarm when armed but not taking off [s], <= 0 off
        ("MIS_TAKEOFF_ALT", 2.5),    # takeoff altitude above home [m]
        ("MPC_LAND_SPEED", 0.7),     # landing descent rate [m/s]
        ("BAT1_CAPACITY", 5000.0),   # [mAh]
        ("BAT1_N_CELLS", 4.0),
        ("BAT_LOW_THR", 0.15),       # warning [fraction]
        ("BAT_CRIT_THR", 0.07),      # action [fraction]
        ("COM_LOW_BAT_ACT", 2.0),    # 0 warn only, 2 land at critical, 3 RTL (land below 0.05)
        ("MAV_SYS_ID", 1.0),         # read-only here
    ),
    sw_version=_version(1, 15, 0),
)

ARDUPILOT = Flavour(
    name="ardupilot",
    autopilot=mav.MAV_AUTOPILOT_ARDUPILOTMEGA,
    modes=(
        Mode("STABILIZE", 0, B.HOLD, _MANUAL),
        Mode("ALT_HOLD", 2, B.HOLD, _MANUAL),
        Mode("GUIDED", 4, B.OFFBOARD, _GUIDED),
        Mode("LOITER", 5, B.HOLD, _MANUAL),
        Mode("RTL", 6, B.RTL, _GUIDED | mav.MAV_MODE_FLAG_AUTO_ENABLED, armable=False),
        Mode("LAND", 9, B.LAND, _GUIDED | mav.MAV_MODE_FLAG_AUTO_ENABLED, armable=False),
        Mode("POSHOLD", 16, B.HOLD, _MANUAL),
        Mode("BRAKE", 17, B.HOLD, _GUIDED, armable=False),
    ),
    boot_mode="STABILIZE", hold_mode="LOITER", offboard_mode="GUIDED", takeoff_mode=None,
    land_mode="LAND", rtl_mode="RTL",
    reject=mav.MAV_RESULT_FAILED,
    params=(
        ("GUID_TIMEOUT", 3.0),       # guided setpoint timeout, then stop (stay GUIDED) [s]
        ("DISARM_DELAY", 10.0),      # auto-disarm on the ground (idle or landed) [s], 0 off
        ("LAND_SPEED", 50.0),        # final descent rate [cm/s]
        ("BATT_CAPACITY", 5000.0),   # [mAh]
        ("BATT_LOW_MAH", 750.0),     # low-battery failsafe below this remaining capacity [mAh]
        ("BATT_FS_LOW_ACT", 1.0),    # 0 none, 1 land, 2 RTL
        ("SYSID_THISMAV", 1.0),      # read-only here
    ),
    sw_version=_version(4, 5, 0),
)

FLAVOURS = {"px4": PX4, "ardupilot": ARDUPILOT}


# ---------------------------------------------------------------------------------- realism
# What the real autopilots do, measured over MAVLink with one probe (../shared/tools/ardupilot/
# README.md "How it behaves", ../shared/tools/px4/README.md "How it behaves" and "Where
# sitl-mock differs"). Every number cites its row. Used unless --ideal; tests/unit/
# test_sitl_realism.py measures each row against the mock with one probe.
I32, I16, I8, F32 = (mav.MAV_PARAM_TYPE_INT32, mav.MAV_PARAM_TYPE_INT16, mav.MAV_PARAM_TYPE_INT8,
                     mav.MAV_PARAM_TYPE_REAL32)


@dataclass(frozen=True, slots=True)
class Span:
    """A measured range [lo, hi]; each vehicle (or event) draws from it with its seeded rng."""

    lo: float
    hi: float

    def draw(self, rng: np.random.Generator) -> float:
        """A value in [lo, hi]."""
        return float(rng.uniform(self.lo, self.hi)) if self.hi > self.lo else self.lo


@dataclass(frozen=True, slots=True)
class Realism:
    """The measured behaviour of one real autopilot (flight.py and vehicle.py read it)."""

    texts: dict[str, str]
    """STATUSTEXT per event ('' = none): armed, disarmed, disarmed_land, disarmed_idle,
    deny_disarm, deny_takeoff, takeoff_detected, landing_detected, failsafe, ready, origin, gps,
    land (entering the land mode), preflight (at the first HEARTBEAT while not ready)."""
    telemetry_from_s: float
    """Nothing at all is sent (or answered) before this, after boot [s]."""
    first_heartbeat_s: float
    """HEARTBEAT and the other streams start here [s]."""
    origin_s: float
    """EKF origin set, local position valid, from here [s] (--ekf-warmup-s overrides)."""
    ready_s: Span
    """Prearm check passes (SYS_STATUS PREARM bit, arming allowed) [s after boot]."""
    standby_s: Span
    """HEARTBEAT system_status UNINIT -> STANDBY [s after boot]."""
    home_s: float
    """HOME_POSITION first available [s after boot]."""
    streams_hz: dict[int, float]
    """Default stream rates [Hz] (absent: off until requested)."""
    land_detect_s: Span
    """Touchdown -> land detector: landed_state ON_GROUND, GCS disarm accepted [s]."""
    setpoint_delay_s: float
    """Transport delay of velocity setpoints; with the response below gives the dead time [s]."""
    loss_from_receipt: bool
    """The setpoint-loss timer counts from receipt (True) or from when the controller got it."""
    quad: QuadParams
    """Velocity response: loop time constant, acceleration and jerk limits."""
    tail_fraction: float = 0.0
    """Share of a velocity step that passes through a slow lag (PX4's slow tail) [0..1]."""
    tail_tau_s: float = 1.0
    """Time constant of that lag [s]."""
    ground_z_m: Span = Span(0.0, 0.0)
    """Local z offset of the estimate from the truth (on the ground and in the air) [m]."""
    pos_noise_m: float = 0.0
    """Std of Gaussian noise on the reported local position, per axis [m]."""
    prflt_extra_s: Span = Span(0.0, 0.0)
    """Auto-disarm armed-without-takeoff comes this much after the parameter's delay [s]."""
    spool_s: float = 0.0
    """After arming on the ground: no lift before this [s] (PX4 spool-up / takeoff detector)."""
    takeoff_ramp_s: float = 0.0
    """Climb-rate limit ramps from 0 to full over this after spool-up [s] (PX4 MPC_TKO_RAMP_T)."""
    descend_m_s: float = 0.0
    """Sink rate of DESCEND modes [m/s]."""
    descend_modes: tuple[str, ...] = ()
    """Pilot-throttle modes that sink without RC (ArduPilot LOITER, ALT_HOLD, ...)."""
    air_start_mode: str = ""
    """Mode of a vehicle started in the air ('' = the flavour's hold mode)."""
    land_mode_detect_s: Span | None = None
    """Touchdown -> land detector in the land mode, if it differs (ArduCopter LAND)."""
    land_mode_disarm_s: Span | None = None
    """Touchdown -> a GCS disarm is accepted in the land mode before the land detector's
    ON_GROUND (PX4: at "maybe landed") [s]; None: only once ON_GROUND."""
    disarm_on_land_mode: bool = False
    """Disarm as soon as the land detector triggers in the land mode (ArduCopter LAND)."""
    needs_rc: tuple[str, ...] = ()
    """Modes that refuse arming without RC (PX4 POSCTL, ALTCTL)."""
    params: tuple[tuple[str, float, int], ...] = ()
    """The parameter set (name, default, MAV_PARAM_TYPE), in PARAM_REQUEST_LIST order."""
    param_bytewise: bool = False
    """Integers encoded bytewise in PARAM_VALUE.param_value (PX4) rather than C-cast (ArduPilot)."""
    sysid_param: str = "MAV_SYS_ID"
    gps_after_origin_s: float = math.inf
    """Status text "gps" this long after the origin (ArduPilot: GPS in use ≈50 s after boot)."""


def _accel_bank_deg(accel_m_s2: float) -> float:
    """Bank angle whose g tan(bank) is the given horizontal acceleration [deg]."""
    return math.degrees(math.atan(accel_m_s2 / GRAVITY_M_S2))


M = mav
ARDUPILOT_REAL = Realism(
    texts={"armed": "Arming motors", "disarmed": "Disarming motors",  # "status texts" row
           "disarmed_land": "Disarming motors", "disarmed_idle": "Disarming motors",
           "deny_disarm": "", "deny_takeoff": "",  # "disarm" / "takeoff" rows: FAILED, no text
           "takeoff_detected": "", "landing_detected": "", "failsafe": "",
           "ready": "", "origin": "EKF3 IMU0 origin set", "gps": "EKF3 IMU0 is using GPS",
           "land": "", "preflight": ""},
    telemetry_from_s=0.0,
    first_heartbeat_s=0.0,
    origin_s=28.0,                  # "start-up": local position ≈28 s after boot (EKF origin)
    ready_s=Span(0.0, 0.0),         # arming needs the position estimate: from the origin
    standby_s=Span(0.0, 0.0),
    home_s=0.0,                     # home comes with the origin (HOME_POSITION needs it)
    streams_hz={M.MAVLINK_MSG_ID_HEARTBEAT: 1.0,  # "default telemetry": HEARTBEAT 1 Hz,
                M.MAVLINK_MSG_ID_TIMESYNC: 0.1},  # STATUSTEXT, TIMESYNC until requested
    land_detect_s=Span(3.1, 3.5),   # "disarm": FAILED for 3.1–3.5 s after touchdown;
                                    # ON_GROUND ≈3 s after touchdown (issue 9: +3.45 s)
    loss_from_receipt=True,         # "modes": GUIDED setpoint timeout 3.27 s (GUID_TIMEOUT 3)
    setpoint_delay_s=0.10,          # "1 m/s GUIDED velocity step": dead time 0.24 s (with the
    quad=QuadParams(                # loop below), t63 0.73 s, t90 1.28 s, peak 1.44 m/s², 0–3 %
        tau_vel_xy_s=0.5, max_jerk_xy_m_s3=5.0,  # PSC_JERK_XY 5 m/s³
        max_bank_deg=_accel_bank_deg(2.5),      # WPNAV_ACCEL 250 cm/s²
        max_descent_m_s=2.5),                   # LOITER without RC: "Hit ground at 2.50 m/s"
    descend_m_s=2.5,                # "LOITER with no RC input": descends (PILOT_SPEED_UP 250)
    descend_modes=("STABILIZE", "ALT_HOLD", "LOITER", "POSHOLD"),
    air_start_mode="BRAKE",         # "modes": BRAKE 17 holds (LOITER would sink)
    land_mode_detect_s=Span(2.0, 2.2),  # "Mocap instead of GPS": LAND, auto-disarm 2.1 s after
    disarm_on_land_mode=True,           # touchdown
    params=(
        ("GUID_TIMEOUT", 3.0, F32),     # "modes": GUIDED setpoint timeout 3.27 s measured
        ("DISARM_DELAY", 10.0, I8),     # "GUIDED, armed on the ground": disarms after 10 s
        ("LAND_SPEED", 50.0, I16),      # [cm/s]
        ("FS_GCS_ENABLE", 0.0, I8),     # GCS failsafe off (ArduCopter default)
        ("FS_GCS_TIMEOUT", 5.0, F32),   # [s]
        ("WPNAV_ACCEL", 250.0, F32),    # [cm/s²] shapes the step response (README)
        ("PSC_JERK_XY", 5.0, F32),      # [m/s³]
        ("PILOT_SPEED_UP", 250.0, I16),  # [cm/s]
        ("PILOT_SPEED_DN", 0.0, I16),   # 0: PILOT_SPEED_UP
        ("BATT_CAPACITY", 5000.0, I32),
        ("BATT_LOW_MAH", 750.0, F32),
        ("BATT_FS_LOW_ACT", 1.0, I8),
        ("MAV_SYSID", 1.0, I16),        # 4.7 replaces SYSID_THISMAV (README "Running it")
    ),
    sysid_param="MAV_SYSID",
    gps_after_origin_s=22.0,        # "start-up": "EKF3 IMU0 is using GPS" ≈50 s (origin 28 s)
)

_PX4_STREAMS_50 = (M.MAVLINK_MSG_ID_ATTITUDE, M.MAVLINK_MSG_ID_ATTITUDE_QUATERNION,
                   M.MAVLINK_MSG_ID_ATTITUDE_TARGET, M.MAVLINK_MSG_ID_LOCAL_POSITION_NED,
                   M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT,
                   M.MAVLINK_MSG_ID_POSITION_TARGET_LOCAL_NED)
PX4_REAL = Realism(
    texts={"armed": "Armed by external command",  # "status texts" row
           "disarmed": "Disarmed by external command",
           "disarmed_land": "Disarmed by landing",
           "disarmed_idle": "Disarmed by auto preflight disarming",
           "deny_disarm": "Disarming denied: not landed", "deny_takeoff": "",
           "takeoff_detected": "Takeoff detected", "landing_detected": "Landing detected",
           "failsafe": "Failsafe activated", "origin": "", "gps": "",
           "land": "Landing at current position",
           # bench/autopilot_table.py, 3 runs: never "Ready for takeoff!" as a STATUSTEXT; this
           # (CRITICAL) at start-up, before the pre-arm bit
           "ready": "", "preflight": "Preflight Fail: heading estimate not stable"},
    telemetry_from_s=0.5,           # "start-up": LOCAL_POSITION_NED and GPS fix after 0.5 s,
    first_heartbeat_s=1.3,          # before the first HEARTBEAT (1.3 s); GPS_GLOBAL_ORIGIN 1.3 s
    origin_s=0.5,
    ready_s=Span(5.4, 7.5),         # ready to arm (prearm bit, "Ready for takeoff!") 5.4–7.5 s
    standby_s=Span(4.4, 5.4),       # STANDBY 4.4–5.4 s
    home_s=2.3,                     # HOME_POSITION 2.3 s
    streams_hz={**{m: 50.0 for m in _PX4_STREAMS_50},  # "default streams": 50 Hz ...
                M.MAVLINK_MSG_ID_GPS_RAW_INT: 5.0, M.MAVLINK_MSG_ID_VFR_HUD: 4.0,
                M.MAVLINK_MSG_ID_HEARTBEAT: 1.0, M.MAVLINK_MSG_ID_SYS_STATUS: 1.0,
                M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: 1.0,
                M.MAVLINK_MSG_ID_BATTERY_STATUS: 0.5, M.MAVLINK_MSG_ID_HOME_POSITION: 0.5},
                # GPS_GLOBAL_ORIGIN: once, when set (vehicle.py; bench/autopilot_table.py)
    land_detect_s=Span(3.8, 5.4),   # "ON_GROUND after touchdown" 1.2–5.4 s and "GCS disarm
                                    # after touchdown" accepted 3.8–6.8 s: both in 3.8–5.4
    land_mode_detect_s=Span(5.4, 5.5),  # "MAV_CMD_NAV_LAND from 2 m": ON_GROUND 5.4 s after
                                        # touchdown, auto-disarm 7.4–7.5 s (COM_DISARM_LAND 2)
    land_mode_disarm_s=Span(1.8, 2.5),  # bench/autopilot_table.py: GCS disarm accepted 6.4–7.1 s
                                        # after NAV_LAND from 2 m (touchdown 4.3–4.75 s), before
                                        # ON_GROUND
    loss_from_receipt=False,        # "setpoints stop": AUTO.RTL 1.1–1.5 s after the last one
    setpoint_delay_s=0.125,         # "1 m/s OFFBOARD velocity step": dead 0.22–0.27 s,
    quad=QuadParams(                # t63 0.97–1.37 s, t90 3.4–4.9 s, peak 1.33–1.45 m/s²
        tau_vel_xy_s=0.25, max_jerk_xy_m_s3=8.0,  # MPC_JERK_MAX 8 m/s³
        max_bank_deg=_accel_bank_deg(3.0)),       # MPC_ACC_HOR 3 m/s²
    tail_fraction=0.5, tail_tau_s=2.5,  # settles slowly (0.80–0.90 m/s after seconds)
    ground_z_m=Span(-0.5, -0.15),   # "local z on the ground": −0.15 to −0.5 m
    pos_noise_m=0.01,
    prflt_extra_s=Span(1.2, 2.2),   # "auto-disarm": 11.2–12.2 s with COM_DISARM_PRFLT 10 s
    needs_rc=("POSCTL", "ALTCTL"),  # "arming without RC": POSCTL TEMPORARILY_REJECTED
    spool_s=1.9,                    # "OFFBOARD from the ground": takeoff detected 1.7–2.3 s
    takeoff_ramp_s=3.0,             # soft ramp: 1.05–1.74 m up 5 s after arming at vz = −1
    params=(                        # "parameters": the full set, integers typed INT32
        ("COM_OF_LOSS_T", 1.0, F32),     # "setpoints stop": after COM_OF_LOSS_T = 1.0 s
        ("COM_OBL_RC_ACT", 0.0, I32),    # 0 Position: no RC, so PX4 falls back to AUTO.RTL
        ("COM_DISARM_LAND", 2.0, F32),   # "auto-disarm": 2.0 s after "Landing detected"
        ("COM_DISARM_PRFLT", 10.0, F32),  # never took off: 11.2–12.2 s
        ("MIS_TAKEOFF_ALT", 2.5, F32),
        ("MPC_LAND_SPEED", 0.7, F32),
        ("MPC_LAND_ALT3", 1.0, F32),     # "MAV_CMD_NAV_LAND from 2 m": touchdown 4.3–4.75 s
        ("MPC_LAND_CRWL", 0.3, F32),     # after the command: 1 m at 0.7, the last 1 m at 0.3
        ("MPC_TKO_RAMP_T", 3.0, F32),
        ("MPC_ACC_HOR", 3.0, F32),
        ("MPC_JERK_MAX", 8.0, F32),
        ("NAV_DLL_ACT", 0.0, I32),       # GCS link loss: off (PX4 default)
        ("NAV_RCL_ACT", 2.0, I32),
        ("COM_RC_IN_MODE", 3.0, I32),
        ("COM_DL_LOSS_T", 10.0, I32),
        ("COM_RCL_EXCEPT", 0.0, I32),
        ("RTL_RETURN_ALT", 60.0, F32),   # "setpoints stop": RTL climbs to the return altitude
        ("RTL_DESCEND_ALT", 30.0, F32),
        ("RTL_CONE_ANG", 45.0, I32),
        ("RTL_MIN_DIST", 10.0, F32),     # within it the cone caps the return altitude
        ("NAV_ACC_RAD", 2.0, F32),       # RTL lands directly within this of home
        ("SYS_HAS_GPS", 1.0, I32),       # 0: no origin until SET_GPS_GLOBAL_ORIGIN
        ("EKF2_GPS_CTRL", 7.0, I32),
        ("EKF2_EV_CTRL", 0.0, I32),
        ("EKF2_HGT_REF", 1.0, I32),
        ("BAT1_CAPACITY", 5000.0, F32),
        ("BAT1_N_CELLS", 4.0, I32),
        ("BAT_LOW_THR", 0.15, F32),
        ("BAT_CRIT_THR", 0.07, F32),
        ("COM_LOW_BAT_ACT", 2.0, I32),   # mock lands (real default 0), as in --ideal
        ("MAV_SYS_ID", 1.0, I32),
    ),
    param_bytewise=True,
)

REALISM = {"px4": PX4_REAL, "ardupilot": ARDUPILOT_REAL}

PX4_OBL_ACTIONS = {0: "RTL", 1: "RTL", 2: "RTL", 3: "RTL", 4: "LAND", 5: "LOITER"}
"""Realistic COM_OBL_RC_ACT: 0 Position, 1 Altitude, 2 Stabilized (need RC: without it PX4
falls back to Return, measured), 3 Return, 4 Land, 5 Hold; 6/7 terminate/disarm."""
