"""The realistic flight logic (flavour.Realism): land detector, PX4 takeoff ramp, PX4 RTL.

:class:`RealFlight` is a :class:`~sitl_mock.flight.Flight` whose hooks do what the real
autopilots were measured to do; --ideal vehicles fly the plain Flight. Pure, as flight.py.
"""

from __future__ import annotations

import math

from sitl_mock.flavour import Behaviour
from sitl_mock.flight import NAN, RTL_ARRIVE_M, RTL_CLIMB_TOL_M, SEV_INFO, Flight


class RealFlight(Flight):
    """Flight with the measured behaviour of ``self.real`` (never None here)."""

    def _start_px4_rtl(self) -> None:
        """PX4 RTL: climb to the return altitude, fly home, land; within NAV_ACC_RAD of home it
        lands at once. The return altitude is PX4's (navigator RTL
        calculate_return_alt_from_cone_half_angle): RTL_RETURN_ALT, or within RTL_MIN_DIST of
        home the cone height dist / tan(RTL_CONE_ANG) if lower; at least 2 NAV_ACC_RAD and the
        current height (measured: "RTL: start return at 497 m (7 m above destination)" 7 m
        from home, bench/autopilot_table.py)."""
        dn, de = self.home_ned[0] - self.pos[0], self.home_ned[1] - self.pos[1]
        dist = math.hypot(dn, de)
        acc_rad = self._p("NAV_ACC_RAD", 2.0)
        if dist < acc_rad:
            self._rtl_phase, self._rtl_landing = "land", True
            self._say(SEV_INFO, "RTL: land at destination")
            return
        alt = self._p("RTL_RETURN_ALT", 60.0)
        cone = self._p("RTL_CONE_ANG", 45.0)
        if cone > 0.0 and dist <= self._p("RTL_MIN_DIST", 10.0):
            alt = min(dist / math.tan(math.radians(min(max(cone, 1.0), 89.0))), alt)
        alt = max(alt, 2.0 * acc_rad, self.home_ned[2] - self.pos[2])
        self._rtl_down = self.home_ned[2] - alt
        self._rtl_phase = "climb"
        amsl = self.home_amsl_m + alt
        self._say(SEV_INFO, f"RTL: start return at {amsl:.0f} m ({alt:.0f} m above destination)")

    def _land_detector(self, t_s: float) -> bool:
        """Realistic land detector: 'landed' Realism.land_detect_s after touchdown, 'flying' at
        lift-off. True when the verdict changed."""
        real = self.real
        assert real is not None
        if not self.on_ground:
            self.touchdown_s = None
            if not self.landed:
                return False
            self.landed = False
            self._text("takeoff_detected", "")
            return True
        if self.landed:
            return False
        if self.touchdown_s is None:
            self.touchdown_s = t_s
            span = real.land_mode_detect_s if (real.land_mode_detect_s and self.behaviour
                                               is Behaviour.LAND) else real.land_detect_s
            self._detect_after_s = span.draw(self.rng)
            if real.land_mode_disarm_s is not None:
                self._disarm_after_s = real.land_mode_disarm_s.draw(self.rng)
            return False
        if t_s - self.touchdown_s < self._detect_after_s:
            return False
        self.landed = True
        self._rtl_phase = ""
        self._text("landing_detected", "")
        return True

    def _may_disarm(self, t_s: float) -> bool:
        """PX4 in its land mode accepts a GCS disarm at "maybe landed", before ON_GROUND
        (Realism.land_mode_disarm_s after touchdown)."""
        real = self.real
        return real is not None and real.land_mode_disarm_s is not None \
            and self.behaviour is Behaviour.LAND and self.touchdown_s is not None \
            and t_s - self.touchdown_s >= self._disarm_after_s

    def _update_climb_limit(self, t_s: float) -> bool:
        """Realistic PX4 takeoff from the ground: no lift for spool_s after arming; from the
        first climb demand after that, climb commands are scaled by a ramp 0 -> 1 over
        takeoff_ramp_s (MPC_TKO_RAMP_T). True when the scale changed."""
        real = self.real
        if real is None or math.isnan(self._climb_limit) or not self.armed:
            return False
        if self._ramp_from_s is None:
            if t_s - self.arm_s < real.spool_s or not self._climb_demanded():
                return False
            self._ramp_from_s = t_s
        since = t_s - self._ramp_from_s
        self._climb_limit = NAN if since >= real.takeoff_ramp_s else since / real.takeoff_ramp_s
        return True

    def _climb_demanded(self) -> bool:
        b = self.behaviour
        if b is Behaviour.TAKEOFF or self._guided_takeoff:
            return True
        vz, az = self._sp[5], self._sp[8]
        return b is Behaviour.OFFBOARD and ((math.isfinite(vz) and vz < 0.0)
                                            or (math.isfinite(az) and az < 0.0))

    def _px4_rtl_progress(self) -> bool:
        """Realistic PX4 RTL phases: climb -> home -> land. True on a phase change."""
        if self._rtl_phase == "climb" and abs(self.pos[2] - self._rtl_down) < RTL_CLIMB_TOL_M:
            self._rtl_phase = "home"
            return True
        if self._rtl_phase == "home":
            dn, de = self.pos[0] - self.home_ned[0], self.pos[1] - self.home_ned[1]
            if dn * dn + de * de < RTL_ARRIVE_M ** 2:
                self._rtl_phase, self._rtl_landing = "land", True
                self._say(SEV_INFO, "RTL: land at destination")
                return True
        if self._rtl_phase == "land":
            return True  # descent rate depends on height
        return False
