"""One probe for the measured behaviour tables (../shared/tools/{ardupilot,px4}/README.md).

Drives a sitl_mock vehicle in lockstep (virtual time, real MAVLink bytes) the way the tables
were measured against the real autopilots over MAVLink: what the GCS sees, timed from
telemetry; touchdown and lift-off from the simulator's truth (as HIL_STATE_QUATERNION /
SIM_STATE were used). tests/unit/test_sitl_realism.py asserts every row inside the measured
range; ``PYTHONPATH=. python -m tests.unit.sitl_probe`` prints the table of docs/sitl_mock.md.
"""

from __future__ import annotations

import math
import statistics
import sys
from collections.abc import Callable

import numpy as np
from pymavlink.dialects.v20 import common as mav

from sitl_mock.config import VehicleConfig
from tests.unit.sitl_lockstep import NAN, Lockstep

ACCEPTED = mav.MAV_RESULT_ACCEPTED
ARM, TAKEOFF, SET_MODE = 400, 22, 176
INTERVAL, REQUEST = 511, 512
LAND = 21
LPN, GPI = mav.MAVLINK_MSG_ID_LOCAL_POSITION_NED, mav.MAVLINK_MSG_ID_GLOBAL_POSITION_INT
ESS, SYS = mav.MAVLINK_MSG_ID_EXTENDED_SYS_STATE, mav.MAVLINK_MSG_ID_SYS_STATUS
ON_GROUND = mav.MAV_LANDED_STATE_ON_GROUND
PX4_OFFBOARD, PX4_HOLD = (129, 6, 0), (129, 4, 3)


class Probe:
    """One vehicle (or several) of a flavour, realistic or --ideal, and the probe's moves."""

    def __init__(self, flavour: str, ideal: bool = False, seed: int = 0,
                 warmup_s: float | None = None,
                 starts: tuple[tuple[float, float, float], ...] = ((0.0, 0.0, 0.0),)) -> None:
        self.flavour, self.ideal = flavour, ideal
        self.ls = Lockstep(*(VehicleConfig(i + 1, flavour, start_ned_m=s, ideal=ideal,
                                           ekf_warmup_s=warmup_s)
                             for i, s in enumerate(starts)), seed=seed)
        self.px4 = flavour == "px4"

    # ------------------------------------------------------------------ reading
    def first(self, kind: str, pred: Callable[[mav.MAVLink_message], bool] = lambda m: True,
              after_s: float = 0.0, i: int = 0) -> float:
        """Time of the first `kind` message after `after_s` satisfying pred (inf: none)."""
        return next((t for t, m in self.ls.log[i] if t > after_s and m.get_type() == kind
                     and pred(m)), math.inf)

    def last(self, kind: str, i: int = 0) -> mav.MAVLink_message:
        return next(m for _, m in reversed(self.ls.log[i]) if m.get_type() == kind)

    def texts(self, after_s: float = 0.0) -> list[str]:
        return [m.text for t, m in self.ls.log[0] if t > after_s and m.get_type() == "STATUSTEXT"]

    def rates_hz(self, window_s: float = 10.0) -> dict[str, float]:
        """Message types and rates seen over the next window_s, asking for nothing."""
        t0 = self.ls.t_s
        self.ls.run(window_s)
        counts: dict[str, int] = {}
        for t, m in self.ls.log[0]:
            if t > t0:
                counts[m.get_type()] = counts.get(m.get_type(), 0) + 1
        return {k: n / window_s for k, n in sorted(counts.items())}

    # ------------------------------------------------------------------ moves
    def result(self, command: int, *params: float, i: int = 0) -> int:
        return self.ls.result(command, *params, i=i)

    def request(self, msg_id: int, hz: float, i: int = 0) -> int:
        return self.result(INTERVAL, msg_id, 1e6 / hz, i=i)

    def request_streams(self, lpn_hz: float = 50.0) -> None:
        """What a GCS asks for (ArduPilot streams nothing until asked; PX4 gets the same)."""
        for i in range(len(self.ls.vehicles)):
            for msg_id, hz in ((LPN, lpn_hz), (GPI, 10.0), (ESS, 5.0), (SYS, 2.0)):
                self.request(msg_id, hz, i)

    def prearm_ok(self, m: mav.MAVLink_message) -> bool:
        return bool(m.onboard_control_sensors_health & mav.MAV_SYS_STATUS_PREARM_CHECK)

    def until(self, pred: Callable[[], bool], timeout_s: float, vel: tuple[float, ...] | None
              = None) -> float:
        """Run (streaming `vel` setpoints at 20 Hz if given) until pred(); the time, inf if not."""
        end = self.ls.t_s + timeout_s
        k = 0
        while self.ls.t_s < end:
            if vel is not None and k % 5 == 0:
                self.ls.velocity(*vel)
            self.ls.step()
            k += 1
            if pred():
                return self.ls.t_s
        return math.inf

    def stream(self, seconds: float, vel: tuple[float, float, float]) -> None:
        self.until(lambda: False, seconds, vel)

    def boot(self, timeout_s: float = 60.0) -> float:
        """Request streams and wait until ready to arm (prearm bit); the ready time."""
        self.until(lambda: self.first("HEARTBEAT") < math.inf, 10.0)  # it answers from then
        self.request_streams()
        t = self.until(lambda: self.ls.v.flight.armable_reason() is None, timeout_s)
        self.ls.run(0.6)
        return t

    def airborne(self, alt_m: float = 2.0) -> float:
        """Take off the flavour's way (ArduPilot: GUIDED, arm, NAV_TAKEOFF; PX4: OFFBOARD climb)
        and hover at alt_m in GUIDED/OFFBOARD; returns the arming time."""
        ls = self.ls
        if self.px4:
            self.stream(1.5, (0.0, 0.0, 0.0))
            assert self.result(SET_MODE, *PX4_OFFBOARD) == ACCEPTED
            assert self.result(ARM, 1) == ACCEPTED
            t_arm = ls.t_s
            self.until(lambda: -ls.pos()[2] > alt_m - 0.15, 30.0, (0.0, 0.0, -0.7))
        else:
            assert self.result(SET_MODE, 1, 4) == ACCEPTED
            assert self.result(ARM, 1) == ACCEPTED
            t_arm = ls.t_s
            assert self.result(TAKEOFF, 0, 0, 0, 0, 0, 0, alt_m) == ACCEPTED
            self.until(lambda: abs(ls.pos()[2] + alt_m) < 0.1, 30.0)
        self.stream(4.0, (0.0, 0.0, 0.0))
        return t_arm

    # ------------------------------------------------------------------ rows
    def step_response(self, repeats: int = 3) -> dict[str, float]:
        """1 m/s velocity step at 2 m (median of `repeats` up and `repeats` down), from
        LOCAL_POSITION_NED vx: dead time (5 %), t63, t90, peak acceleration (0.1 s difference),
        overshoot [%]."""
        rows: list[tuple[float, ...]] = []
        for k in range(2 * repeats):
            v0, v1 = (0.0, 1.0) if k % 2 == 0 else (1.0, 0.0)
            t0 = self.ls.t_s
            self.stream(8.0 if self.px4 else 5.0, (v1, 0.0, 0.0))
            samples = [(t - t0, m.vx) for t, m in self.ls.log[0]
                       if t > t0 and m.get_type() == "LOCAL_POSITION_NED"]
            ts = np.array([s[0] for s in samples])
            sign = 1.0 if v1 > v0 else -1.0
            frac = sign * (np.array([s[1] for s in samples]) - v0)
            dead, t63, t90 = (float(ts[np.argmax(frac > q)]) if (frac > q).any() else math.inf
                              for q in (0.05, 0.63, 0.9))
            n = max(1, round(0.1 / float(np.median(np.diff(ts)))))
            peak = float(np.abs((frac[n:] - frac[:-n]) / (ts[n:] - ts[:-n])).max())
            rows.append((dead, t63, t90, peak, 100.0 * max(0.0, float(frac.max()) - 1.0)))
        keys = ("dead_s", "t63_s", "t90_s", "peak_m_s2", "overshoot_pct")
        return {k: statistics.median(r[j] for r in rows) for j, k in enumerate(keys)}

    def setpoint_timeout_s(self) -> float:
        """GUIDED/OFFBOARD: stream 1 m/s, stop; time until vx falls below 0.95 m/s (ArduPilot
        stops) or the mode leaves OFFBOARD (PX4)."""
        self.stream(4.0, (1.0, 0.0, 0.0))
        t_last = self.ls.t_s - 0.05 + self.ls.dt_s
        if self.px4:
            t = self.until(lambda: self.ls.v.flight.mode.name != "OFFBOARD", 10.0)
        else:
            t = self.until(lambda: self.last("LOCAL_POSITION_NED").vx < 0.95, 10.0)
        return t - t_last

    def descend_to_touchdown(self) -> float:
        """Descend at 0.5 m/s by setpoints until the truth touches the ground; the time."""
        return self.until(lambda: bool(self.ls.fleet.state.on_ground[0]), 30.0, (0.0, 0.0, 0.5))

    def disarm_after_touchdown(self, every_s: float = 0.3) -> tuple[float, float, list[int]]:
        """Land by setpoints, then a non-forced disarm every `every_s` (still streaming vz 0.5):
        (touchdown -> accepted [s], touchdown -> ON_GROUND [s], refusal results)."""
        t_td = self.descend_to_touchdown()
        refusals: list[int] = []
        while self.ls.t_s - t_td < 15.0:
            r = self.result(ARM, 0)
            if r == ACCEPTED:
                break
            refusals.append(r)
            self.stream(every_s, (0.0, 0.0, 0.5))
        t_acc = self.ls.t_s
        self.ls.run(1.0)
        t_on = self.first("EXTENDED_SYS_STATE", lambda m: m.landed_state == ON_GROUND, t_td)
        return t_acc - t_td, t_on - t_td, refusals

    def waypoint_overshoot_m(self, leg_m: float = 13.0) -> float:
        """Fly a leg at 1 m/s by velocity setpoints, stop when the reported position reaches
        its end; how far past it the vehicle goes [m]."""
        x0 = self.last("LOCAL_POSITION_NED").x
        self.until(lambda: self.last("LOCAL_POSITION_NED").x - x0 >= leg_m, 30.0,
                   (1.0, 0.0, 0.0))
        self.stream(5.0, (0.0, 0.0, 0.0))
        xs = [m.x for _, m in self.ls.log[0][-2000:] if m.get_type() == "LOCAL_POSITION_NED"]
        return max(xs) - x0 - leg_m

    def nav_land(self) -> tuple[float, float, float]:
        """MAV_CMD_NAV_LAND from the hover: (command -> touchdown, touchdown -> ON_GROUND,
        touchdown -> auto-disarm) [s]."""
        t0 = self.ls.t_s
        assert self.result(LAND) == ACCEPTED
        t_td = self.until(lambda: bool(self.ls.fleet.state.on_ground[0]), 30.0)
        t_dis = self.until(lambda: not self.ls.v.flight.armed, 15.0)
        self.ls.run(1.0)
        t_on = self.first("EXTENDED_SYS_STATE", lambda m: m.landed_state == ON_GROUND, t_td)
        return t_td - t0, t_on - t_td, t_dis - t_td

    def landed_states(self, after_s: float) -> list[int]:
        """The sequence of distinct EXTENDED_SYS_STATE landed states since after_s."""
        seq: list[int] = []
        for t, m in self.ls.log[0]:
            if t > after_s and m.get_type() == "EXTENDED_SYS_STATE" and \
                    (not seq or seq[-1] != m.landed_state):
                seq.append(m.landed_state)
        return seq

    def two_vehicle_frames(self) -> tuple[float, float]:
        """Two vehicles booted 14 m apart: (distance between their LOCAL_POSITION_NED, between
        their GLOBAL_POSITION_INT) [m]."""
        self.boot()
        lp = [self.last("LOCAL_POSITION_NED", i) for i in (0, 1)]
        gp = [self.last("GLOBAL_POSITION_INT", i) for i in (0, 1)]
        d_local = math.hypot(lp[0].x - lp[1].x, lp[0].y - lp[1].y)
        lat0 = math.radians(gp[0].lat / 1e7)
        dn = math.radians((gp[1].lat - gp[0].lat) / 1e7) * 6378137.0
        de = math.radians((gp[1].lon - gp[0].lon) / 1e7) * 6378137.0 * math.cos(lat0)
        return d_local, math.hypot(dn, de)


def _fmt(x: float, unit: str = "") -> str:
    return "never" if math.isinf(x) else f"{x:.2f}{unit}"


def measure(flavour: str, ideal: bool) -> dict[str, str]:
    """Every row of the table for one configuration (the docs/sitl_mock.md column)."""
    out: dict[str, str] = {}
    p = Probe(flavour, ideal)
    p.ls.run(10.0)
    out["first heartbeat"] = _fmt(p.first("HEARTBEAT"), " s")
    rates = p.rates_hz(10.0)
    out["default streams (no request)"] = f"{len(rates)} types: " + ", ".join(
        f"{k} {v:g}" for k, v in rates.items())
    p = Probe(flavour, ideal)
    t_ready = p.boot()
    out["local position from"] = _fmt(p.first("LOCAL_POSITION_NED"), " s")
    out["ready to arm"] = _fmt(t_ready, " s")
    t_arm = p.airborne()
    out["takeoff"] = f"armed at {t_arm:.1f} s"
    r = p.step_response()
    out["1 m/s step"] = (f"dead {r['dead_s']:.2f} s, t63 {r['t63_s']:.2f} s, t90 "
                         f"{_fmt(r['t90_s'], ' s')}, peak {r['peak_m_s2']:.2f} m/s², "
                         f"overshoot {r['overshoot_pct']:.1f} %")
    out["13 m leg at 1 m/s, overshoot"] = f"{p.waypoint_overshoot_m():.2f} m"
    out["setpoint timeout"] = _fmt(p.setpoint_timeout_s(), " s")
    p = Probe(flavour, ideal)
    p.boot()
    p.airborne()
    td, on, dis = p.nav_land()
    out["NAV_LAND from 2 m"] = (f"touchdown {td:.2f} s after the command, ON_GROUND +{on:.2f} s, "
                                f"auto-disarm +{dis:.2f} s")
    p = Probe(flavour, ideal)
    p.boot()
    p.request(ESS, 10.0)
    p.airborne()
    acc, on_ground, refusals = p.disarm_after_touchdown(0.3 if p.px4 else 0.1)
    out["disarm after touchdown"] = f"accepted {acc:.2f} s after ({len(refusals)} refused)"
    out["ON_GROUND after touchdown"] = _fmt(on_ground, " s")
    p = Probe(flavour, ideal, starts=((0.0, 0.0, 0.0), (14.0, 0.0, 0.0)))
    d_local, d_global = p.two_vehicle_frames()
    out["two vehicles 14 m apart"] = (f"LOCAL_POSITION_NED {d_local:.2f} m apart, "
                                      f"GLOBAL_POSITION_INT {d_global:.2f} m")
    return out


def main() -> int:
    flavours = sys.argv[1:] or ["ardupilot", "px4"]
    for flavour in flavours:
        real, ideal = measure(flavour, False), measure(flavour, True)
        print(f"\n### {flavour}\n| row | mock (realistic) | mock --ideal |\n|---|---|---|")
        for key in real:
            print(f"| {key} | {real[key]} | {ideal[key]} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())


__all__ = ["NAN", "Probe", "measure"]
