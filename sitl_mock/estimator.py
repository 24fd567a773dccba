"""Start-up and local frame of one realistic vehicle: boot timeline, EKF origin, readiness. Pure.

--ideal has no Estimator: one shared NED frame (origin = --home), ready at boot. Realistic
(flavour.Realism): nothing before ``telemetry_from_s``; the EKF origin is where the vehicle
booted (``origin_s`` after boot, or when SET_GPS_GLOBAL_ORIGIN arrives on a vehicle without
GPS), so each vehicle's LOCAL_POSITION_NED is relative to its own boot point; PX4's origin
altitude sits ``ground_z_m`` below the ground, so local z reads that offset on the ground.
"""

from __future__ import annotations

import numpy as np
from pymavlink.dialects.v20 import common as mav

from sitl_mock import telemetry as tm
from sitl_mock.config import HomeGeo
from sitl_mock.flavour import Realism

_EARLY = frozenset((mav.MAVLINK_MSG_ID_LOCAL_POSITION_NED, mav.MAVLINK_MSG_ID_GPS_RAW_INT))
"""PX4 sends these before its first HEARTBEAT."""
NOT_READY = {"px4": "Arming denied: Resolve system health failures first",
             "ardupilot": "PreArm: Need Position Estimate"}


class Estimator:
    """Boot timeline and EKF origin of one vehicle (drawn from the vehicle's seeded rng)."""

    def __init__(self, real: Realism, flavour: str, home: HomeGeo, boot_ned_m: list[float],
                 t_s: float, rng: np.random.Generator, warmup_s: float | None,
                 noise_rng: np.random.Generator | None = None) -> None:
        self.real, self.flavour, self.home = real, flavour, home
        self.boot_s = t_s
        self.boot_ned_m = [boot_ned_m[0], boot_ned_m[1], 0.0]
        self.z_offset_m = real.ground_z_m.draw(rng)
        ready = real.ready_s.draw(rng)
        if flavour == "px4":
            self.origin_at_s = real.origin_s
            self.ready_at_s = ready if warmup_s is None else max(warmup_s, real.origin_s)
        else:
            self.origin_at_s = real.origin_s if warmup_s is None else warmup_s
            self.ready_at_s = max(ready, self.origin_at_s)
        self.standby_at_s = min(real.standby_s.draw(rng), self.ready_at_s)
        self.origin_ned_m: list[float] | None = None
        self.origin_geo: tuple[int, int, int] | None = None
        """GPS_GLOBAL_ORIGIN (lat degE7, lon degE7, alt mm AMSL)."""
        self.announced_ready = self.announced_gps = self.announced_preflight = False
        self._noise_rng = noise_rng if noise_rng is not None else rng

    def since_boot(self, t_s: float) -> float:
        """Time since (re)boot [s]."""
        return t_s - self.boot_s

    def set_origin(self, origin_ned_m: list[float],
                   geo: tuple[int, int, int] | None = None) -> None:
        """Make ``origin_ned_m`` (fleet frame) the EKF origin; ``geo``: GPS_GLOBAL_ORIGIN as set
        by a GCS (default: the geodetic position of origin_ned_m)."""
        self.origin_ned_m = list(origin_ned_m)
        h = self.home
        self.origin_geo = geo or tm.ned_to_geodetic(h.lat_deg, h.lon_deg, h.alt_amsl_m,
                                                    origin_ned_m)

    def update(self, t_s: float, has_gps: bool) -> list[tuple[int, str]]:
        """Advance the timeline; returns the status texts due (severity, text): the pre-flight
        failure at the first HEARTBEAT while not ready, origin set, GPS in use, ready."""
        texts: list[tuple[int, str]] = []
        since = self.since_boot(t_s)
        if not self.announced_preflight and since >= self.real.first_heartbeat_s \
                and self.not_ready(t_s) is not None:
            self.announced_preflight = True
            if self.real.texts["preflight"]:
                texts.append((mav.MAV_SEVERITY_CRITICAL, self.real.texts["preflight"]))
        if self.origin_ned_m is None and has_gps and since >= self.origin_at_s:
            n, e, _ = self.boot_ned_m
            self.set_origin([n, e, -self.z_offset_m])
            if self.real.texts["origin"]:
                texts.append((mav.MAV_SEVERITY_INFO, self.real.texts["origin"]))
        gps_s = self.origin_at_s + self.real.gps_after_origin_s
        if not self.announced_gps and has_gps and since >= gps_s:
            self.announced_gps = True
            if self.real.texts["gps"]:
                texts.append((mav.MAV_SEVERITY_INFO, self.real.texts["gps"]))
        if self.not_ready(t_s) is None and not self.announced_ready:
            self.announced_ready = True
            if self.real.texts["ready"]:
                texts.append((mav.MAV_SEVERITY_INFO, self.real.texts["ready"]))
        return texts

    def not_ready(self, t_s: float) -> str | None:
        """Why arming is refused by the estimator / prearm checks now, or None."""
        if self.origin_ned_m is None or self.since_boot(t_s) < self.ready_at_s:
            return NOT_READY[self.flavour]
        return None

    def uninit(self, t_s: float) -> bool:
        """PX4's HEARTBEAT system_status is UNINIT (before STANDBY, or without an origin)."""
        return self.flavour == "px4" and (self.origin_ned_m is None
                                          or self.since_boot(t_s) < self.standby_at_s)

    def available(self, msg_id: int, t_s: float) -> bool:
        """May this stream message be sent now?"""
        since = self.since_boot(t_s)
        if since < self.real.telemetry_from_s:
            return False
        if since < self.real.first_heartbeat_s and msg_id not in _EARLY:
            return False
        if msg_id in tm.NEEDS_ORIGIN and self.origin_ned_m is None:
            return False
        return not (msg_id == mav.MAVLINK_MSG_ID_HOME_POSITION and since < self.real.home_s)

    def local_ned(self, pos_ned_m: list[float], noisy: bool) -> list[float]:
        """A fleet-frame position in this vehicle's local frame (plus estimate noise)."""
        o = self.origin_ned_m or self.boot_ned_m
        out = [pos_ned_m[0] - o[0], pos_ned_m[1] - o[1], pos_ned_m[2] - o[2]]
        if noisy and self.real.pos_noise_m > 0.0:
            noise = self._noise_rng.normal(0.0, self.real.pos_noise_m, 3)
            out = [x + float(dx) for x, dx in zip(out, noise, strict=True)]
        return out
