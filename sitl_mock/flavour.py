"""Autopilot flavours: what differs between the PX4 and the ArduCopter emulation. Pure tables.

Every flavour mode maps to one flavour-independent :class:`Behaviour` that vehicle.py flies.
Numbers follow ../shared/MAVLINK_VEHICLE.md (PX4 custom_mode = sub << 24 | main << 16;
ArduCopter custom_mode = mode number).
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

from pymavlink.dialects.v20 import common as mav


class Behaviour(enum.Enum):
    """What the vehicle does in a mode, independent of the flavour."""

    HOLD = "hold"          # hold the position where the mode was entered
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
