"""What one controller tick runs on and returns, shared by every caller of
:class:`gcs.control.fleet.FleetController` (the daemon's loops and the lockstep simulation)."""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass, field

import numpy as np

from gcs.core.command import CommandOutput
from gcs.core.remote_fleet import Obstacles

#: (pos_ned_m, vel_ned_m_s, vel_des_ned_m_s, present, d_sep_m) -> CommandOutput
Avoider = Callable[[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray | None],
                   CommandOutput]

Event = tuple[str, dict[str, object]]
"""(kind, fields): what the flight log, Zenoh and the console get."""


@dataclass(frozen=True, slots=True)
class Snapshot:
    """What one tick runs on, for the controller's N vehicles (rows)."""

    t_s: float
    """Mission clock [s]: 0 at the first tick."""
    pos_ned_m: np.ndarray
    """(N, 3) position [m; NED]; NaN where never seen."""
    vel_ned_m_s: np.ndarray
    """(N, 3) velocity [m/s; NED]; NaN where never seen."""
    on_ground: np.ndarray
    """(N,) bool: on the ground (the autopilot's landed state, or the model's contact)."""
    fresh: np.ndarray
    """(N,) bool: the state is current; only these vehicles may be sent setpoints."""
    d_sep_m: np.ndarray | None = None
    """(N,) per-vehicle separation (grown for stale vehicles) [m]; None: params.d_sep_m."""
    excluded: np.ndarray | None = None
    """(N,) bool: vehicles that must get no setpoints (lost, alarmed, landing on their own)."""
    obstacles: Obstacles | None = None
    """Other shards' vehicles (gcs.core.remote_fleet): avoided, never commanded, in no
    metric of this controller's runs."""


@dataclass(frozen=True, slots=True)
class TickOutput:
    """Everything one tick decided. Arrays are rows of vehicles."""

    t_s: float
    command: CommandOutput
    """What the avoidance method commanded (every intermediate, for the log)."""
    pos_ned_m: np.ndarray
    """(N, 3) the positions the tick ran on (a never-seen vehicle: its last mission's start
    pad, else the origin) [m; NED]."""
    vel_ned_m_s: np.ndarray
    """(N, 3) the velocities the tick ran on (never seen: zero) [m/s; NED]."""
    present: np.ndarray
    """(N,) bool: airborne, avoided and avoiding, counted in the metrics."""
    phase: tuple[str, ...]
    """Per vehicle mission phase ("ground", "takeoff", "goto", "hover", "land", "idle")."""
    actions: tuple[tuple[int, str], ...]
    """Mission actions to carry out now, (row, "arm" | "takeoff" | "land" | "disarm")."""
    send: np.ndarray
    """(N,) bool: vehicles to send a setpoint to this tick."""
    sane: np.ndarray
    """(N,) bool: the setpoint passed the last gate; where False a zero-velocity hold goes out."""
    events: tuple[Event, ...]
    done: bool
    """The mission ended this tick or before (completed or failed)."""


@dataclass
class RunOutcome:
    """How the run is going; read by the summary."""

    started: bool = False
    done: bool = False
    completed: bool = False
    failure: str | None = None
    abandoned: dict[int, str] = field(default_factory=dict)
    """sys_id -> why the mission gave up on it (link lost, velocity alarm, autopilot)."""


def separation_events(ids: list[int], pairs: Iterable[tuple[int, int]], conflict: np.ndarray,
                      previous: np.ndarray) -> list[Event]:
    """The events of one tick's separation check: each pair newly below d_sep, and each vehicle
    entering or leaving conflict since ``previous`` (rows -> system ids by ``ids``)."""
    events: list[Event] = [("separation_below_d_sep", {"vehicles": [ids[i], ids[j]]})
                           for i, j in pairs]
    conflict = np.asarray(conflict, bool)
    for row in np.flatnonzero(conflict != previous):
        events.append(("conflict_entered" if conflict[row] else "conflict_left",
                       {"vehicle": ids[row]}))
    return events
