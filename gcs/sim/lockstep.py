"""Lockstep simulation: a mission flown on the quadrotor model, deterministic, fast.

Each control tick (params.rate_hz, 50 Hz by default), from one frozen snapshot:
mission executor -> v_d -> avoidance method -> setpoint -> quadrotor model, which is
integrated in ``physics_substeps`` steps per tick with the setpoint held. Every tick of every
vehicle goes to the flight log. No sockets, no clock.

Avoidance methods (``SimOptions.method``), each on the same vehicle model, encounters and rate:

* ``"drca"``: the command path (u_d -> DRCA -> setpoint; ``SimOptions.path``).
* ``"orca"``: RVO2's ORCA (gcs/sim/orca.py); its new velocity is the horizontal velocity setpoint.
* ``"none"``: the horizontal velocity setpoint is v_d (no avoidance; the baseline).

``orca`` and ``none`` always send velocity setpoints (``path`` applies to DRCA only). Their log
rows keep DRCA's geometric flags (in_bound, conflict, collision, p+/p-), computed with DRCA
inactive, so that separation metrics and conflict re-entries are defined the same way for every
method; their ``u_ne_m_s2`` is the acceleration the sent setpoint amounts to on the additive path,
(setpoint - v)/dt, and their mode is "free". The wall time of the avoidance call alone (DRCA's
command path, ORCA's step including its Python marshalling, or the copy of v_d) is measured per
tick with ``perf_counter`` and summarised in :class:`SimSummary` (``compute_ms_*``).
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from drca_common.dynamics import Command, QuadParams, QuadState, set_armed, step_quad
from gcs.control.controller import Controller
from gcs.control.summary import run_summary
from gcs.control.tick import Snapshot
from gcs.core.command import CommandOutput, DrcaStep, RunPath, apply_geofence
from gcs.core.params import DrcaParams
from gcs.kernels import drca_step_for, executor_kernels_for, run_path_for
from gcs.log.flightlog import FlightLogWriter
from gcs.log.records import params_record, tick_record
from gcs.mission.model import Mission
from gcs.sim.orca import TIME_HORIZON_S as ORCA_TIME_HORIZON_S

#: Avoidance methods of a lockstep run.
METHODS = ("drca", "orca", "none")
#: The avoidance algorithms each method has active (logged: the thesis ran two unknowingly).
ALGORITHMS: dict[str, tuple[str, ...]] = {"drca": ("drca",), "orca": ("orca",), "none": ()}


@dataclass(frozen=True, slots=True)
class SimSummary:
    """The JSON summary of a run (keys are a contract: see docs/cli.md)."""

    mission: str
    vehicles: int
    duration_s: float
    completed: bool
    collisions: int
    min_separation_m: float
    min_margin_m: float
    conflict_reentries: int
    max_speed_m_s: float
    log: str | None
    failed: str | None = None
    method: str = "drca"
    """Avoidance method flown: "drca", "orca" or "none"."""
    compute_ms_mean: float = float("nan")
    """Mean wall time of the avoidance call per tick, all vehicles together [ms]."""
    compute_ms_median: float = float("nan")
    """Median of the same [ms]."""
    compute_ms_p99: float = float("nan")
    """99th percentile of the same [ms]."""

    ticks: int = 0
    """Control ticks flown."""

    def to_json(self) -> dict[str, Any]:
        """The run summary (gcs.control.summary): the networked run's keys too, null here."""
        out = dataclasses.asdict(self)
        for key in ("min_separation_m", "min_margin_m", "compute_ms_mean", "compute_ms_median",
                    "compute_ms_p99"):
            if not np.isfinite(out[key]):
                out[key] = None  # undefined: no airborne pair, or no tick
        # the model is the truth: what the run believed is what happened
        out.update(true_collisions=out["collisions"],
                   true_min_separation_m=out["min_separation_m"], belief_agrees_with_truth=True)
        return run_summary(out)


@dataclass(frozen=True, slots=True)
class SimOptions:
    """How to fly a lockstep run."""

    path: str = "velocity"
    """Command path: "velocity" (Boeing additive velocity) or "acceleration"."""
    quad: QuadParams = field(default_factory=QuadParams)
    physics_substeps: int = 4
    max_duration_s: float = 600.0
    method: str = "drca"
    """Avoidance method: "drca", "orca" or "none" (no avoidance: the comparison baseline)."""
    command_delay_s: float = 0.0
    """Horizontal setpoints reach the vehicle this late (the thesis's delay study: "storing each
    vehicle's velocity command for a finite time"); a multiple of the tick. The vertical setpoint
    is not delayed: a delayed altitude loop oscillates through the ground and the airborne
    height, which is not what the study is about. Until the first delayed setpoint arrives the
    vehicle holds zero horizontal velocity."""
    orca_time_horizon_s: float = ORCA_TIME_HORIZON_S
    """ORCA only: its time horizon [s] (gcs/sim/orca.py explains the default)."""
    observer: Callable[[TickSample], None] | None = None
    """Called once per tick with what the tick flew (studies record trajectories with it)."""

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise ValueError(f"method must be one of {METHODS}, got {self.method!r}")


@dataclass(frozen=True, slots=True)
class TickSample:
    """One tick as seen by an observer. Arrays are the run's own: do not modify them."""

    t_s: float
    pos_ned_m: np.ndarray
    """(N, 3) position [m; NED]."""
    vel_ned_m_s: np.ndarray
    """(N, 3) velocity [m/s; NED]."""
    acc_ned_m_s2: np.ndarray
    """(N, 3) achieved acceleration of the vehicle model [m/s^2; NED]."""
    present: np.ndarray
    """(N,) bool: airborne, taking part in avoidance and metrics."""
    phase: tuple[str, ...]
    """Per vehicle mission phase ("ground", "takeoff", "goto", "hover", "land", "idle")."""
    output: CommandOutput
    """What the avoidance method commanded this tick."""


def run_lockstep(mission: Mission, params: DrcaParams, *, options: SimOptions | None = None,
                 log_path: str | Path | None = None) -> SimSummary:
    """Fly ``mission`` in lockstep and return its summary; log every tick to ``log_path``."""
    options = options or SimOptions()
    writer = FlightLogWriter(log_path) if log_path is not None else None
    try:
        return _fly(mission, params, options, writer)
    finally:
        if writer is not None:
            writer.close()


def _start_state(mission: Mission) -> QuadState:
    pos = np.array([[v.start_ne_m[0], v.start_ne_m[1], -v.start_alt_m]
                    for v in mission.vehicles], dtype=float)
    return QuadState.at_rest(pos)


def _fly(mission: Mission, params: DrcaParams, options: SimOptions,
         writer: FlightLogWriter | None) -> SimSummary:
    n = len(mission.vehicles)
    tick_s = params.tick_s
    state = _start_state(mission)
    active = np.array([v.drca for v in mission.vehicles], dtype=bool)
    orca = _make_orca(options, n, params)
    drca_step, run_path = drca_step_for(params), run_path_for(params)
    compute_s: list[float] = []

    def avoid(pos: np.ndarray, vel: np.ndarray, v_d: np.ndarray, present: np.ndarray,
              d_sep_m: np.ndarray | None) -> CommandOutput:
        return _avoid(options, pos, vel, v_d, params, active, present, orca, compute_s,
                      drca_step, run_path)

    controller = Controller(mission, params, command_path=options.path, avoid=avoid,
                            executor_kernels=executor_kernels_for(params))
    controller.start()
    delay_ticks = round(options.command_delay_s / tick_s)
    pending: list[Command] = []
    if writer is not None:
        writer.meta(_meta(mission, params, options))
        writer.event(0.0, "mission_started")
    everyone = np.ones(n, bool)
    t_s = 0.0
    for k in range(int(options.max_duration_s / tick_s) + 1):
        t_s = k * tick_s
        tick = controller.step(Snapshot(t_s, state.pos_ned_m, state.vel_ned_m_s,
                                        state.on_ground, fresh=everyone))
        events = tick.events + controller.account(tick)
        state = _apply_actions(state, tick.actions)
        out = tick.command
        if writer is not None:
            for kind, fields in events:
                writer.event(t_s, kind, **fields)
            writer.tick(t_s, tick_record(out, tick.pos_ned_m, tick.vel_ned_m_s, tick.present,
                                         tick.phase))
        if options.observer is not None:
            options.observer(TickSample(t_s, state.pos_ned_m, state.vel_ned_m_s,
                                        state.acc_ned_m_s2, tick.present, tick.phase, out))
        if tick.done:
            break
        current = Command(np.nan_to_num(out.setpoint_vel_ned_m_s, nan=0.0),
                          out.setpoint_acc_ned_m_s2)
        pending.append(current)
        command = _delayed(pending.pop(0) if len(pending) > delay_ticks else Command.hold(n),
                           current)
        for _ in range(options.physics_substeps):
            state = step_quad(state, command, tick_s / options.physics_substeps, options.quad)
    tracker, outcome = controller.metrics, controller.outcome
    if writer is not None:
        writer.event(t_s, "run_finished", completed=outcome.completed, failure=outcome.failure)
    return SimSummary(
        mission=mission.name, vehicles=n, duration_s=round(t_s, 6), completed=outcome.completed,
        collisions=tracker.collisions, min_separation_m=tracker.min_separation_m,
        min_margin_m=tracker.min_margin_m, conflict_reentries=tracker.conflict_reentries,
        max_speed_m_s=controller.max_speed_m_s,
        log=str(writer.path) if writer is not None else None,
        failed=outcome.failure, method=options.method, ticks=k + 1,
        **_compute_stats_ms(compute_s))


def _delayed(horizontal: Command, vertical: Command) -> Command:
    """The horizontal setpoints of one command with the vertical ones of another."""
    if horizontal is vertical:
        return vertical
    vel = horizontal.vel_ned_m_s.copy()
    vel[:, 2] = vertical.vel_ned_m_s[:, 2]
    if horizontal.acc_ned_m_s2 is None and vertical.acc_ned_m_s2 is None:
        return Command(vel)
    acc = np.full_like(vel, np.nan) if horizontal.acc_ned_m_s2 is None \
        else horizontal.acc_ned_m_s2.copy()
    acc[:, 2] = np.nan if vertical.acc_ned_m_s2 is None else vertical.acc_ned_m_s2[:, 2]
    return Command(vel, acc)


def _make_orca(options: SimOptions, n: int, params: DrcaParams) -> Any:
    if options.method != "orca":
        return None
    from gcs.sim.orca import OrcaAvoider

    return OrcaAvoider(n, params, time_horizon_s=options.orca_time_horizon_s,
                       rng=np.random.default_rng(0))  # seeded: a run is reproducible


def _avoid(options: SimOptions, pos: np.ndarray, vel: np.ndarray, vel_des_ned_m_s: np.ndarray,
           params: DrcaParams, active: np.ndarray, present: np.ndarray, orca: Any,
           compute_s: list[float], drca_step: DrcaStep, run_path: RunPath) -> CommandOutput:
    """One tick of the avoidance method; appends the timed call's wall time to compute_s."""
    if options.method == "drca":
        t0 = time.perf_counter()
        out = run_path(options.path, pos, vel, vel_des_ned_m_s, params, active=active,
                       present=present, drca_step=drca_step)
        compute_s.append(time.perf_counter() - t0)
        return out
    t0 = time.perf_counter()
    v_d = apply_geofence(pos, vel_des_ned_m_s, params.geofence)
    if orca is not None:
        vel_new_ne = orca.step(pos[:, :2], vel[:, :2], v_d[:, :2], present=present)
        vel_new_ne = np.where((active & present)[:, None], vel_new_ne, v_d[:, :2])
    else:
        vel_new_ne = v_d[:, :2].copy()
    compute_s.append(time.perf_counter() - t0)
    return _baseline_output(pos, vel, v_d, vel_new_ne, params, present, drca_step)


def _baseline_output(pos: np.ndarray, vel: np.ndarray, v_d: np.ndarray, vel_new_ne: np.ndarray,
                     params: DrcaParams, present: np.ndarray,
                     drca_step: DrcaStep) -> CommandOutput:
    """CommandOutput of a non-DRCA tick: DRCA's geometric flags (DRCA inactive), our setpoint."""
    gain_s = params.dt_gain_s
    u_d = (v_d[:, :2] - vel[:, :2]) / gain_s
    flags = drca_step(pos[:, :2], vel[:, :2], u_d, params,
                      active=np.zeros(len(pos), bool), present=present)
    setpoint = v_d.copy()
    setpoint[:, :2] = vel_new_ne
    u_equiv = (vel_new_ne - vel[:, :2]) / gain_s
    result = dataclasses.replace(flags, u_ne_m_s2=u_equiv)
    return CommandOutput("velocity", v_d, u_d, result, setpoint.copy(), setpoint - v_d,
                         setpoint_vel_ned_m_s=setpoint,
                         setpoint_acc_ned_m_s2=np.full_like(v_d, np.nan))


def _compute_stats_ms(compute_s: list[float]) -> dict[str, float]:
    if not compute_s:
        return {}
    ms = np.asarray(compute_s) * 1e3
    return {"compute_ms_mean": float(ms.mean()), "compute_ms_median": float(np.median(ms)),
            "compute_ms_p99": float(np.percentile(ms, 99))}


def _apply_actions(state: QuadState, actions: tuple[tuple[int, str], ...]) -> QuadState:
    """Arm/disarm as the mission asks; takeoff and land are carried by the guidance itself."""
    if not actions:
        return state
    armed = state.armed.copy()
    for index, action in actions:
        if action == "arm":
            armed[index] = True
        elif action == "disarm":
            armed[index] = False
    return set_armed(state, armed)


def _meta(mission: Mission, params: DrcaParams, options: SimOptions) -> dict[str, Any]:
    return {
        "kind": "lockstep",
        "mission": {"name": mission.name, "path": str(mission.path),
                    "text": _read_text(mission.path)},
        "vehicles": {"sys_id": [v.sys_id for v in mission.vehicles],
                     "drca": [bool(v.drca) for v in mission.vehicles]},
        "params": params_record(params),
        "algorithms": list(ALGORITHMS[options.method]),
        "method": options.method,
        "command_path": options.path if options.method == "drca" else "velocity",
        "rate_hz": params.rate_hz,
        "quad_model": dataclasses.asdict(options.quad),
        "command_delay_s": options.command_delay_s,
        **({"orca_time_horizon_s": options.orca_time_horizon_s}
           if options.method == "orca" else {}),
    }


def _read_text(path: object) -> str | None:
    try:
        return Path(str(path)).read_text()
    except OSError:
        return None
