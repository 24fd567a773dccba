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
    known: np.ndarray | None = None
    """(N,) bool: the caller already ran ``FleetController.sanitize`` (pos and vel are finite
    everywhere; these rows were measured), so the step does not again; None: it does."""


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


#: How long [s] a vehicle must have been out of conflict before ``conflict_left`` is reported:
#: one at the edge of another's cone, hovering or passing, goes in and out of conflict at the
#: tick rate (at 100 hovering vehicles 3 m apart, 10 entries and 10 leaves a tick, 1,000
#: events a second on the log and Zenoh). The tick's own conflict flags are in the drca samples.
CONFLICT_CLEAR_S = 0.5


class ConflictEvents:
    """Each vehicle's conflict as reported in events: entered at the first tick in conflict,
    left once out of it for CONFLICT_CLEAR_S; in between, in again is no new event."""

    def __init__(self, n: int) -> None:
        self.reported = np.zeros(n, bool)
        """(N,) in conflict as the last event said."""
        self._clear_since_s = np.full(n, np.nan)
        """(N,) when the vehicle's conflict last ended [s]; NaN while in conflict."""

    def update(self, t_s: float, conflict: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """One tick's (N,) conflict flags -> (entered, left): (N,) bool, the events due now."""
        conflict = np.asarray(conflict, bool)
        since = self._clear_since_s
        self._clear_since_s = np.where(conflict, np.nan, np.where(np.isnan(since), t_s, since))
        entered = conflict & ~self.reported
        held = t_s - self._clear_since_s >= CONFLICT_CLEAR_S - 1e-9    # ticks: k period
        left = ~conflict & self.reported & held
        self.reported = (self.reported | entered) & ~left
        return entered, left


def separation_events(ids: list[int], pairs: Iterable[tuple[int, int]], entered: np.ndarray,
                      left: np.ndarray) -> list[Event]:
    """The events of one tick's separation check: each pair newly below d_sep, and each vehicle
    entering or leaving conflict (ConflictEvents; rows -> system ids by ``ids``)."""
    events: list[Event] = [("separation_below_d_sep", {"vehicles": [ids[i], ids[j]]})
                           for i, j in pairs]
    for row in np.flatnonzero(entered | left):
        events.append(("conflict_entered" if entered[row] else "conflict_left",
                       {"vehicle": ids[row]}))
    return events
