"""DRCA parameters: a frozen dataclass with the thesis defaults and their validation.

Defaults are Melander (2010) Table 6.1: d_sep 1.0 m, s_max 1.25 m/s, u_max 5.6638 m/s^2
(30 degree bank), eps 1.0, dt = 0.4 s_max/u_max, bound (gamma) 6.0 m, 50 Hz.
Units are SI; see docs/conventions.md.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

from gcs.errors import ConfigError

#: Gravity as the thesis rounds it [m/s^2].
GRAVITY_M_S2 = 9.81
#: Horizontal acceleration at a 30 degree bank: g tan(30 deg) = 5.6638 m/s^2 (thesis Table 6.1).
BANK_30_ACCEL_M_S2 = GRAVITY_M_S2 * math.tan(math.radians(30.0))

TURNS = ("left", "right")
#: Deconfliction maneuvers: the thesis's all-turn-left (with maintenance), or the safety-barrier
#: filter of gcs/core/barrier.py (docs/drca.md, "The barrier maneuver").
MANEUVERS = ("all_turn_left", "barrier")
DECOMPOSITIONS = ("world", "body")
KERNELS = ("numpy", "numba")


class ParamError(ConfigError):
    """A parameter broke a rule. ``param`` names it; the message says the rule."""

    def __init__(self, param: str, message: str) -> None:
        super().__init__(f"{param}: {message}")
        self.param = param


def theorem1_spacing_m(speed_m_s: float, u_max_m_s2: float, d_sep_m: float) -> float:
    """Loiter spacing of thesis Theorem 1 for two equal vehicles [m].

    A vehicle turning with normal acceleration ``u`` at speed ``s`` flies a circle of radius
    s^2/u; two never collide if they start two diameters plus d_sep apart: 4 s^2/u + d_sep.
    The thesis writes 2 s_i/u_i + 2 s_j/u_j + d with u a turn *rate* (Lalish's unicycle); with u
    an acceleration [m/s^2] that is too small above 1 m/s (docs/drca.md; a property test found it).
    """
    return 4.0 * speed_m_s**2 / u_max_m_s2 + d_sep_m


@dataclass(frozen=True, slots=True)
class Geofence:
    """Axis-aligned keep-in box on the horizontal plane [m; NED].

    Within ``margin_m`` of a side, the desired-velocity component pointing out of the box is set
    to zero before u_d is formed (thesis chapter 4).
    """

    north_min_m: float
    north_max_m: float
    east_min_m: float
    east_max_m: float
    margin_m: float = 1.0

    def __post_init__(self) -> None:
        if not self.north_min_m < self.north_max_m:
            raise ParamError("geofence", "north_min_m must be < north_max_m")
        if not self.east_min_m < self.east_max_m:
            raise ParamError("geofence", "east_min_m must be < east_max_m")
        if self.margin_m < 0:
            raise ParamError("geofence.margin_m", f"must be >= 0, got {self.margin_m}")


@dataclass(frozen=True, slots=True)
class DrcaParams:
    """Parameters of DRCA and of the command path. Every field is SI."""

    d_sep_m: float = 1.0
    """Minimum allowed separation of vehicle centres [m]. Raising it makes every cone wider, so
    vehicles deviate earlier and further. Must be > 0."""

    s_max_m_s: float = 1.25
    """Maximum horizontal speed [m/s]. Above it, S removes every control component that would
    add speed. Must be > 0."""

    u_max_m_s2: float = BANK_30_ACCEL_M_S2
    """Maximum horizontal acceleration per axis and in norm [m/s^2]; u_min = -u_max. The
    deconfliction maneuver turns at this rate. Must be > 0."""

    eps_m_s: float = 1.0
    """Width of the spring-like buffer around each collision cone in velocity space [m/s].
    Larger: reacts earlier and smoother, but eps above the flight speed makes vehicles shy away
    from everything (thesis flight test 1). Must satisfy 0 < eps <= s_max."""

    dt_s: float | None = None
    """Gain of the Boeing additive-velocity path [s]: u_d = (v_d - v)/dt, v_cmd = v + u dt.
    Not a time step. Default 0.4 s_max/u_max (thesis). Smaller: slower vehicles. Must be > 0."""

    gamma_m: float = 6.0
    """The "bound": only vehicles closer than this are considered [m]. Must exceed the Theorem 1
    loiter spacing at s_max, or the maneuver's guarantee is void."""

    turn: str = "left"
    """Deconfliction maneuver direction, the same for all vehicles: "left" (counter-clockwise
    seen from above, the thesis's all-turn-left) or "right"."""

    decomposition: str = "world"
    """Axes t, n of the p_t/p_n decomposition: "world" (north, east; quadrotors, as the thesis)
    or "body" (t along the velocity, n = L t; unicycle-type vehicles)."""

    hover_speed_m_s: float = 0.05
    """Below this speed a vehicle has no heading: the hovering rule applies [m/s]."""

    rate_hz: float = 50.0
    """Control loop rate [Hz]."""

    accel_tau_s: float = 0.5
    """Acceleration command path only: u_d = (v_d - v)/accel_tau_s [s]. Must be > 0."""

    geofence: Geofence | None = None
    """Optional keep-in box; None disables boundary keeping."""

    maneuver: str = "all_turn_left"
    """"all_turn_left": the thesis's maneuver and maintenance (``turn`` picks the side).
    "barrier": u_d plus a liveness bias to the ``turn`` side, filtered by pairwise safety-barrier
    half-planes (gcs/core/barrier.py): no maintenance push, so vehicles can hover close."""

    barrier_margin_m: float = 0.2
    """Barrier only: look-ahead segments are kept d_sep + this apart [m]; absorbs what a real
    vehicle does differently from the double integrator (lag, overshoot). Must be >= 0."""

    barrier_brake_m_s2: float | None = None
    """Barrier only: braking deceleration the certificate assumes [m/s^2]. Default u_max/2.
    Smaller: longer look-ahead T = s_max/brake + lag, earlier and gentler reactions."""

    barrier_lag_s: float = 0.1
    """Barrier only: reaction lag of the vehicle (attitude loop, link, command delay) added to
    the look-ahead [s]. Must be >= 0."""

    vel_tau_s: float = 0.25
    """Barrier on the velocity path only: the vehicle's velocity-loop time constant [s]. The
    filtered acceleration u is sent as v + u vel_tau_s so that the vehicle flies u (the thesis's
    gain dt would fly u dt/tau, a third of it). Must be > 0."""

    barrier_turn_deg: float = 60.0
    """Barrier only: liveness bias. A vehicle in conflict steers toward its desired velocity
    rotated this much to the ``turn`` side [deg]. 0 disables it. Must be in [0, 90]."""

    barrier_bias_horizon_s: float = 2.0
    """Barrier only: the liveness bias turns a vehicle only for a conflict its desired velocity
    would reach within this time (contact at d_sep) [s]. Larger: earlier and more turning
    (inf: any in-bound conflict, the first version; 2x T slower in random traffic, BENCHMARKS.md);
    smaller: straighter paths, later turns. Safety does not depend on it. Must be > 0."""

    barrier_approach_s: float = 0.0
    """Barrier only: time constant of a pair's approach to D [s]. Per tick a pair's segment gap
    may lose at most tick/this of its excess over D, within a band of 2 s_max times this (a
    discrete exponential barrier; farther apart a pair closes freely to the band), so the
    filter starts slowing a closing pair before the boundary rather than at it. 0: the whole
    excess in one tick (the ideal double integrator needs no more). A vehicle whose velocity
    loop lags its command sets about that loop's response time. Must be >= 0."""

    kernel: str = "numpy"
    """Implementation of the DRCA step: "numpy" (gcs/core/drca.py, the reference) or "numba"
    (gcs/kernels/drca_numba.py, compiled, the same results to 1e-9; docs/drca.md). Where numba
    is missing, "numba" runs numpy with a warning."""

    def __post_init__(self) -> None:
        for name in ("d_sep_m", "s_max_m_s", "u_max_m_s2", "eps_m_s", "gamma_m", "rate_hz",
                     "accel_tau_s", "hover_speed_m_s", "vel_tau_s"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise ParamError(name, f"must be a finite number > 0, got {value!r}")
        if self.dt_s is None:
            object.__setattr__(self, "dt_s", 0.4 * self.s_max_m_s / self.u_max_m_s2)
        elif not (math.isfinite(self.dt_s) and self.dt_s > 0):
            raise ParamError("dt_s", f"must be a finite number > 0, got {self.dt_s!r}")
        if self.eps_m_s > self.s_max_m_s:
            raise ParamError(
                "eps_m_s",
                f"eps {self.eps_m_s:g} m/s must not exceed s_max {self.s_max_m_s:g} m/s "
                "(the buffer would be wider than any speed flown; thesis flight test 1)")
        spacing = theorem1_spacing_m(self.s_max_m_s, self.u_max_m_s2, self.d_sep_m)
        if self.gamma_m <= spacing:
            raise ParamError(
                "gamma_m",
                f"gamma {self.gamma_m:g} m must exceed the Theorem 1 loiter spacing "
                f"4 s_max^2/u_max + d_sep = {spacing:.3f} m")
        self._check_barrier()
        if self.turn not in TURNS:
            raise ParamError("turn", f"must be one of {TURNS}, got {self.turn!r}")
        if self.decomposition not in DECOMPOSITIONS:
            raise ParamError("decomposition",
                             f"must be one of {DECOMPOSITIONS}, got {self.decomposition!r}")
        if self.kernel not in KERNELS:
            raise ParamError("kernel", f"must be one of {KERNELS}, got {self.kernel!r}")

    def _check_barrier(self) -> None:
        if self.maneuver not in MANEUVERS:
            raise ParamError("maneuver", f"must be one of {MANEUVERS}, got {self.maneuver!r}")
        for name in ("barrier_margin_m", "barrier_lag_s", "barrier_turn_deg",
                     "barrier_approach_s"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value >= 0):
                raise ParamError(name, f"must be a finite number >= 0, got {value!r}")
        if not (isinstance(self.barrier_bias_horizon_s, int | float)
                and self.barrier_bias_horizon_s > 0):
            raise ParamError("barrier_bias_horizon_s",
                             f"must be a number > 0, got {self.barrier_bias_horizon_s!r}")
        if self.barrier_turn_deg > 90:
            raise ParamError("barrier_turn_deg", f"must be <= 90, got {self.barrier_turn_deg!r}")
        limit = self.u_max_m_s2 * math.cos(math.pi / 8)
        if self.barrier_brake_m_s2 is None:
            object.__setattr__(self, "barrier_brake_m_s2", 0.5 * self.u_max_m_s2)
        elif not (math.isfinite(self.barrier_brake_m_s2)
                  and 0 < self.barrier_brake_m_s2 <= limit):
            raise ParamError("barrier_brake_m_s2",
                             f"must be in (0, u_max cos(pi/8) = {limit:.3f}], got "
                             f"{self.barrier_brake_m_s2!r}")
        if self.maneuver == "barrier":
            reach = self.d_sep_m + self.barrier_margin_m + 2.0 * self.s_max_m_s * (
                self.s_max_m_s / self.brake_m_s2 + self.barrier_lag_s + self.tick_s)
            if self.gamma_m <= reach:
                raise ParamError(
                    "gamma_m",
                    f"gamma {self.gamma_m:g} m must exceed the barrier's sensing need "
                    f"d_sep + margin + 2 s_max (T + tick) = {reach:.3f} m")

    @property
    def brake_m_s2(self) -> float:
        """barrier_brake_m_s2 after defaulting [m/s^2] (never None)."""
        assert self.barrier_brake_m_s2 is not None
        return self.barrier_brake_m_s2

    @property
    def dt_gain_s(self) -> float:
        """dt after defaulting [s] (never None)."""
        assert self.dt_s is not None
        return self.dt_s

    @property
    def tick_s(self) -> float:
        """Control period 1/rate_hz [s]."""
        return 1.0 / self.rate_hz

    def check_flight_speed(self, speed_m_s: float) -> None:
        """Reject eps above the fastest speed a mission flies (the thesis's flight test 1)."""
        if self.eps_m_s > speed_m_s:
            raise ParamError(
                "eps_m_s",
                f"eps {self.eps_m_s:g} m/s is above the mission's fastest commanded speed "
                f"{speed_m_s:g} m/s (must be <= flight speed)")


def params_from_mapping(values: dict[str, object], base: DrcaParams | None = None) -> DrcaParams:
    """Build DrcaParams from ``name -> value``; unknown names are a ParamError naming them."""
    base = base or DrcaParams()
    known = {f.name for f in dataclasses.fields(DrcaParams)} - {"geofence"}
    changes: dict[str, object] = {}
    for name, value in values.items():
        if name not in known:
            raise ParamError(name, f"unknown parameter (known: {', '.join(sorted(known))})")
        changes[name] = value
    if "dt_s" not in changes and base.dt_s is not None and (
            "s_max_m_s" in changes or "u_max_m_s2" in changes):
        changes["dt_s"] = None  # keep dt derived from s_max/u_max unless set explicitly
    if "barrier_brake_m_s2" not in changes and "u_max_m_s2" in changes:
        changes["barrier_brake_m_s2"] = None  # keep the brake derived from u_max
    return dataclasses.replace(base, **changes)  # type: ignore[arg-type]
