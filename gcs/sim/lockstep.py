"""Lockstep simulation: a mission flown on the quadrotor model, deterministic, fast.

Each control tick (params.rate_hz, 50 Hz by default), from one frozen snapshot:
mission executor -> v_d -> command path (u_d -> DRCA -> setpoint) -> quadrotor model, which is
integrated in ``physics_substeps`` steps per tick with the setpoint held. Every tick of every
vehicle goes to the flight log. No sockets, no clock.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from gcs.core.command import run_path
from gcs.core.params import DrcaParams
from gcs.log.flightlog import FlightLogWriter
from gcs.log.records import params_record, tick_record
from gcs.mission.executor import MissionExecutor
from gcs.mission.model import Mission
from gcs.sim.metrics import SeparationTracker
from sitl_mock.dynamics import Command, QuadParams, QuadState, set_armed, step_quad

#: Height above ground from which a vehicle takes part in avoidance and in the metrics [m].
AIRBORNE_ALT_M = 0.2

#: The avoidance algorithms a lockstep run has active (logged: the thesis ran two unknowingly).
ALGORITHMS = ("drca",)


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

    def to_json(self) -> dict[str, Any]:
        out = dataclasses.asdict(self)
        for key in ("min_separation_m", "min_margin_m"):
            if not np.isfinite(out[key]):
                out[key] = None  # no two vehicles were ever airborne together
        return out


@dataclass(frozen=True, slots=True)
class SimOptions:
    """How to fly a lockstep run."""

    path: str = "velocity"
    """Command path: "velocity" (Boeing additive velocity) or "acceleration"."""
    quad: QuadParams = field(default_factory=QuadParams)
    physics_substeps: int = 4
    max_duration_s: float = 600.0
    drca_enabled: bool = True
    """False flies every vehicle with no avoidance (comparison baseline)."""
    command_delay_s: float = 0.0
    """Setpoints reach the vehicle this late (the thesis's delay study); a multiple of the tick."""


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
    executor = MissionExecutor(mission, s_max_m_s=params.s_max_m_s)
    active = np.array([v.drca for v in mission.vehicles]) & options.drca_enabled
    tracker = SeparationTracker(n, params.d_sep_m, radius_m=params.gamma_m)
    delay_ticks = round(options.command_delay_s / tick_s)
    pending: list[Command] = []
    if writer is not None:
        writer.meta(_meta(mission, params, options))
    max_speed = 0.0
    t_s = 0.0
    completed, failed = False, None
    for k in range(int(options.max_duration_s / tick_s) + 1):
        t_s = k * tick_s
        guidance = executor.tick(t_s, state.pos_ned_m, state.vel_ned_m_s, state.on_ground)
        state = _apply_actions(state, guidance.actions, writer, t_s, mission)
        present = -state.pos_ned_m[:, 2] > AIRBORNE_ALT_M
        out = run_path(options.path, state.pos_ned_m, state.vel_ned_m_s,
                       guidance.vel_des_ned_m_s, params, active=active, present=present)
        res = out.drca
        for i, j in tracker.update(state.pos_ned_m[:, :2], present, res.in_bound, res.conflict):
            if writer is not None:
                writer.event(t_s, "separation_below_d_sep", vehicles=[
                    mission.vehicles[i].sys_id, mission.vehicles[j].sys_id])
        max_speed = max(max_speed, float(np.linalg.norm(state.vel_ned_m_s[:, :2], axis=1).max()))
        if writer is not None:
            writer.tick(t_s, tick_record(out, state.pos_ned_m, state.vel_ned_m_s, present,
                                         guidance.phase))
        if guidance.failed is not None or guidance.completed:
            completed, failed = guidance.completed and guidance.failed is None, guidance.failed
            break
        pending.append(Command(np.nan_to_num(out.setpoint_vel_ned_m_s, nan=0.0),
                               out.setpoint_acc_ned_m_s2))
        command = pending.pop(0) if len(pending) > delay_ticks else Command.hold(n)
        for _ in range(options.physics_substeps):
            state = step_quad(state, command, tick_s / options.physics_substeps, options.quad)
    return SimSummary(
        mission=mission.name, vehicles=n, duration_s=round(t_s, 6), completed=completed,
        collisions=tracker.collisions, min_separation_m=tracker.min_separation_m,
        min_margin_m=tracker.min_margin_m, conflict_reentries=tracker.conflict_reentries,
        max_speed_m_s=max_speed, log=str(writer.path) if writer is not None else None,
        failed=failed)


def _apply_actions(state: QuadState, actions: tuple[tuple[int, str], ...],
                   writer: FlightLogWriter | None, t_s: float, mission: Mission) -> QuadState:
    """Arm/disarm as the mission asks; takeoff and land are carried by the guidance itself."""
    if not actions:
        return state
    armed = state.armed.copy()
    for index, action in actions:
        if action == "arm":
            armed[index] = True
        elif action == "disarm":
            armed[index] = False
        if writer is not None:
            writer.event(t_s, action, vehicle=mission.vehicles[index].sys_id)
    return set_armed(state, armed)


def _meta(mission: Mission, params: DrcaParams, options: SimOptions) -> dict[str, Any]:
    return {
        "kind": "lockstep",
        "mission": {"name": mission.name, "path": str(mission.path),
                    "text": _read_text(mission.path)},
        "vehicles": {"sys_id": [v.sys_id for v in mission.vehicles],
                     "drca": [bool(v.drca) for v in mission.vehicles]},
        "params": params_record(params),
        "algorithms": list(ALGORITHMS) if options.drca_enabled else [],
        "command_path": options.path,
        "rate_hz": params.rate_hz,
        "quad_model": dataclasses.asdict(options.quad),
        "command_delay_s": options.command_delay_s,
    }


def _read_text(path: object) -> str | None:
    try:
        return Path(str(path)).read_text()
    except OSError:
        return None
