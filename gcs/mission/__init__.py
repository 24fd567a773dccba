"""Mission scripts: a small Perl-flavoured language for multi-vehicle flight tests.

``load_mission(path)`` / ``parse_mission(text)`` turn a script into a checked, elaborated
:class:`Mission`; :class:`MissionExecutor` runs it as a pure state machine fed time and vehicle
states. Language reference and grammar: docs/missions.md.
"""

from gcs.mission.elaborate import load_mission, parse_mission
from gcs.mission.executor import Guidance, MissionExecutor
from gcs.mission.model import (
    Arrive,
    Barrier,
    Command,
    Goto,
    Hover,
    Issue,
    Land,
    Mission,
    Sleep,
    Step,
    Takeoff,
    VehicleDecl,
    Wait,
)

__all__ = [
    "Arrive", "Barrier", "Command", "Goto", "Guidance", "Hover", "Issue", "Land", "Mission",
    "MissionExecutor", "Sleep", "Step", "Takeoff", "VehicleDecl", "Wait", "load_mission",
    "parse_mission",
]
