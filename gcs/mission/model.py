"""The elaborated mission: frozen dataclasses, the executable plan (see docs/missions.md).

Frames and units (docs/conventions.md): positions are local NED in metres with the origin on the
ground, but mission scripts speak (north, east) and *altitude up* ``alt_m`` = -down, because that
is how people write flight plans. Durations are seconds, speeds m/s. ``line``/``col`` (1-based)
point at the command's keyword in the script, 0 when built by hand.

A field that is ``None`` was not given in the script and takes the executor's default
(``climb_speed_m_s``, ``arrive_radius_m``), so one place owns each default.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

__all__ = [
    "Arrive", "Barrier", "Command", "Goto", "Hover", "Issue", "Land", "Mission", "Sleep", "Step",
    "Takeoff", "VehicleDecl", "Wait",
]


@dataclass(frozen=True, slots=True)
class VehicleDecl:
    """A vehicle taking part in the mission."""

    sys_id: int
    """MAVLink system id (1..255)."""
    start_ne_m: tuple[float, float]
    """Start position (north, east) [m; local NED]."""
    start_alt_m: float
    """Start altitude [m; up, above ground]; 0 = on the ground (needs a takeoff)."""
    drca: bool
    """Whether this vehicle runs DRCA. False: it does not avoid, but others still avoid it."""
    line: int = 0
    col: int = 0


@dataclass(frozen=True, slots=True)
class Takeoff:
    """Arm if on the ground, climb (or descend) to ``alt_m`` and hold there."""

    alt_m: float
    """Target altitude [m; up, above ground], > 0."""
    speed_m_s: float | None = None
    """Vertical speed [m/s], > 0; None: the executor's ``climb_speed_m_s``."""
    line: int = 0
    col: int = 0
    kind: ClassVar[str] = "takeoff"


@dataclass(frozen=True, slots=True)
class Goto:
    """Track a carrot moving in a straight line to the waypoint at ``speed_m_s``."""

    north_m: float
    east_m: float
    alt_m: float | None
    """Waypoint altitude [m; up]; None keeps the current altitude setpoint (2-D goto)."""
    speed_m_s: float
    """Carrot speed [m/s], > 0 (required in scripts: no hidden default tracker speed)."""
    line: int = 0
    col: int = 0
    kind: ClassVar[str] = "goto"


@dataclass(frozen=True, slots=True)
class Arrive:
    """Wait until the vehicle is within ``radius_m`` of its setpoint; fail after ``timeout_s``."""

    timeout_s: float
    radius_m: float | None = None
    """Arrival radius [m], > 0; None: the executor's ``arrive_radius_m``."""
    line: int = 0
    col: int = 0
    kind: ClassVar[str] = "arrive"


@dataclass(frozen=True, slots=True)
class Hover:
    """Hold position for ``duration_s`` (airborne only)."""

    duration_s: float
    line: int = 0
    col: int = 0
    kind: ClassVar[str] = "hover"


@dataclass(frozen=True, slots=True)
class Wait:
    """Like Hover, but also allowed on the ground (then the vehicle just stays there)."""

    duration_s: float
    line: int = 0
    col: int = 0
    kind: ClassVar[str] = "wait"


@dataclass(frozen=True, slots=True)
class Land:
    """Descend at ``speed_m_s`` until on the ground, then disarm."""

    speed_m_s: float | None = None
    """Descent speed [m/s], > 0; None: the executor's ``climb_speed_m_s``."""
    line: int = 0
    col: int = 0
    kind: ClassVar[str] = "land"


Command = Takeoff | Goto | Arrive | Hover | Wait | Land


@dataclass(frozen=True, slots=True)
class Issue:
    """Script step: append ``command`` to vehicle ``sys_id``'s queue (never blocks)."""

    sys_id: int
    command: Command


@dataclass(frozen=True, slots=True)
class Barrier:
    """Script step: wait until the listed vehicles (None: all) have empty queues and are done."""

    vehicles: tuple[int, ...] | None
    line: int = 0
    col: int = 0


@dataclass(frozen=True, slots=True)
class Sleep:
    """Script step: pause the script (not the vehicles) for ``duration_s``."""

    duration_s: float
    line: int = 0
    col: int = 0


Step = Issue | Barrier | Sleep


@dataclass(frozen=True)
class Mission:
    """A loaded, statically checked mission. Treat ``params``/``param_locations`` as read-only."""

    name: str
    """File stem, e.g. ``scenario1_head_on``."""
    path: str
    vehicles: tuple[VehicleDecl, ...]
    """In declaration order; the executor indexes vehicles 0..N-1 in this order."""
    params: dict[str, float | str]
    """``param NAME => value`` overrides, unvalidated (the settings layer checks names/values)."""
    param_locations: dict[str, tuple[int, int]]
    """Where each param was set: name → (line, col)."""
    plan: tuple[Step, ...]
    """The elaborated script: every loop unrolled, every expression evaluated."""

    @property
    def sys_ids(self) -> tuple[int, ...]:
        return tuple(v.sys_id for v in self.vehicles)

    def vehicle(self, sys_id: int) -> VehicleDecl:
        for decl in self.vehicles:
            if decl.sys_id == sys_id:
                return decl
        raise KeyError(f"no vehicle {sys_id} in mission {self.name!r}")

    def commands_for(self, sys_id: int) -> tuple[Command, ...]:
        """Every command issued to ``sys_id``, in order."""
        return tuple(s.command for s in self.plan if isinstance(s, Issue) and s.sys_id == sys_id)
