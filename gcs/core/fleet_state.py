"""Which state each vehicle is flown on: mocap, its own telemetry, or where it may be.

Rule (docs/daemon.md), per vehicle and tick; a sample is *usable* when it is fresh and passes the
plausibility gate (gcs.core.plausibility: finite, inside the plausible volume, below the speed
limit, no jump the speed limit forbids); rejected samples are counted per vehicle and source:
1. mocap fresh (age <= mocap timeout): mocap position and mocap-derived velocity;
2. else telemetry fresh and link up: the vehicle's LOCAL_POSITION_NED;
3. else, if it was ever known: its last known position, zero velocity, and a separation
   d_sep + 2 min(s_last * age, cap) that grows with the time it has been unseen, so the others
   keep clear of everywhere it may have gone; it is "stale" and gets no setpoints;
4. never seen: source "none", position NaN.
A vehicle flown on its telemetry also gets d_sep + 2 telemetry_error_m: a pair uses the mean of
its two separations, so the pair keeps d_sep plus both estimates' errors between them.
Pure numpy; arrays are (N, 3) NED, rows are vehicles.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gcs.core.plausibility import Plausibility

SOURCES = ("mocap", "telemetry", "last_known", "none")

#: Height above ground from which a vehicle takes part in avoidance and in the metrics [m]
#: (the lockstep simulation and the daemon both use it: docs/daemon.md, Limits).
AIRBORNE_ALT_M = 0.2
#: Horizontal distance [m] (plus the fleet's telemetry_error_m) within which a vehicle's own
#: telemetry must have agreed with its mocap, the last time both were fresh, to stand in for
#: mocap gone stale: telemetry in another frame (a local origin the fleet frame does not know)
#: would put the vehicle elsewhere.
TELEMETRY_AGREE_M = 0.5


def airborne(pos_ned_m: np.ndarray) -> np.ndarray:
    """(N,) bool: higher than AIRBORNE_ALT_M above the ground (down = 0); NaN is not."""
    return -np.asarray(pos_ned_m)[:, 2] > AIRBORNE_ALT_M


@dataclass(frozen=True, slots=True)
class FleetSnapshot:
    """One frozen snapshot of the fleet, what a control tick runs on."""

    pos_ned_m: np.ndarray
    vel_ned_m_s: np.ndarray
    source: tuple[str, ...]
    age_s: np.ndarray
    """(N,) age of the data used [s]; for last_known, time since it was last fresh."""
    fresh: np.ndarray
    """(N,) bool: source is mocap or telemetry (the vehicle may be sent setpoints)."""
    d_sep_m: np.ndarray
    """(N,) per-vehicle separation for DRCA (grown for stale vehicles) [m]."""


class StateFusion:
    """Keeps the last fresh state of N vehicles between ticks."""

    def __init__(self, n: int, d_sep_m: float, uncertainty_cap_m: float = 2.0,
                 plausibility: Plausibility | None = None,
                 telemetry_error_m: float = 0.0) -> None:
        self.d_sep_m = d_sep_m
        self.telemetry_error_m = telemetry_error_m
        self.cap_m = uncertainty_cap_m
        self.plausibility = plausibility or Plausibility()
        self.last_pos = np.full((n, 3), np.nan)
        self.last_speed = np.zeros(n)
        self.last_fresh_t = np.full(n, -np.inf)
        self.rejected_mocap = np.zeros(n, np.int64)
        """(N,) fresh mocap samples the gate refused, per vehicle (counted once per tick)."""
        self.rejected_telemetry = np.zeros(n, np.int64)
        """(N,) fresh telemetry samples the gate refused, per vehicle (once per tick)."""
        self.telemetry_ok = np.zeros(n, bool)
        """(N,) the last fuse's telemetry sample passed the gate (the monitor uses no other)."""
        self.telemetry_refused = np.zeros(n, bool)
        """(N,) the last fuse had a fresh telemetry sample and the gate refused it, whichever
        source the vehicle flew on (with mocap fresh: telemetry in another frame, or false)."""
        self.telemetry_agrees = np.ones(n, bool)
        """(N,) the vehicle's telemetry was within TELEMETRY_AGREE_M of its mocap the last
        time both were fresh (True until then): only then may it stand in for stale mocap."""

    def _gate(self, now_s: float, pos: np.ndarray, vel: np.ndarray) -> np.ndarray:
        gate = self.plausibility
        ok = gate.sample_ok(pos, vel) & gate.jump_ok(pos, self.last_pos,
                                                     now_s - self.last_fresh_t)
        return np.asarray(ok)

    def fuse(self, now_s: float, *, mocap_pos: np.ndarray, mocap_vel: np.ndarray,
             mocap_age_s: np.ndarray, mocap_timeout_s: float, tel_pos: np.ndarray,
             tel_vel: np.ndarray, tel_age_s: np.ndarray, tel_timeout_s: float,
             link_up: np.ndarray) -> FleetSnapshot:
        mocap_fresh = mocap_age_s <= mocap_timeout_s
        mocap_ok = self._gate(now_s, mocap_pos, mocap_vel)
        use_mocap = mocap_fresh & mocap_ok
        tel_current = (tel_age_s <= tel_timeout_s) & link_up
        tel_ok = self._gate(now_s, tel_pos, tel_vel)
        both = use_mocap & tel_current & tel_ok
        if both.any():
            with np.errstate(all="ignore"):
                off_m = np.linalg.norm(tel_pos[:, :2] - mocap_pos[:, :2], axis=1)
            agree = off_m <= TELEMETRY_AGREE_M + self.telemetry_error_m
            self.telemetry_agrees = np.where(both, agree, self.telemetry_agrees)
        tel_fresh = ~use_mocap & tel_current & self.telemetry_agrees
        self.telemetry_ok = tel_ok
        self.telemetry_refused = tel_current & ~tel_ok
        use_tel = tel_fresh & tel_ok
        self.rejected_mocap += mocap_fresh & ~mocap_ok
        self.rejected_telemetry += tel_fresh & ~tel_ok
        fresh = use_mocap | use_tel
        pos = np.where(use_mocap[:, None], mocap_pos, tel_pos)
        vel = np.where(use_mocap[:, None], mocap_vel, tel_vel)
        age = np.where(use_mocap, mocap_age_s, tel_age_s)
        self.last_pos[fresh] = pos[fresh]
        self.last_speed[fresh] = np.linalg.norm(vel[fresh, :2], axis=1)
        self.last_fresh_t[fresh] = now_s
        known = np.isfinite(self.last_pos).all(axis=1)
        stale = ~fresh & known
        unseen_s = np.where(known, now_s - self.last_fresh_t, 0.0)
        pos = np.where(fresh[:, None], pos, self.last_pos)
        vel = np.where(fresh[:, None], vel, 0.0)
        age = np.where(fresh, age, np.where(known, unseen_s, np.inf))
        growth = np.where(stale, 2.0 * np.minimum(self.last_speed * unseen_s, self.cap_m), 0.0)
        growth += np.where(use_tel, 2.0 * self.telemetry_error_m, 0.0)
        source = tuple(SOURCES[k] for k in np.select(
            [use_mocap, use_tel, stale], [0, 1, 2], 3))
        return FleetSnapshot(pos, vel, source, age, fresh, self.d_sep_m + growth)
