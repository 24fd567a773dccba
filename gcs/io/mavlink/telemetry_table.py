"""The hot telemetry of a fleet's links as one struct of arrays, written by the receive handlers.

The control loop reads every vehicle's position, velocity, heartbeat, landed state, mode and
status-text count at every tick. Gathered from N link objects in Python that was about 1 ms of
a 100-vehicle tick; here each :class:`~gcs.io.mavlink.link.Telemetry` keeps those fields in a
row of a shared :class:`TelemetryTable` (its descriptors read and write the row), so the loop
takes them as arrays. A link on its own keeps a table of one row; :meth:`TelemetryTable.bind`
moves the links of a loop into one table, their current values with them.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any, Protocol

import numpy as np
from pymavlink.dialects.v20 import common as mav

#: landed_state of a row whose autopilot never sent EXTENDED_SYS_STATE.
NO_LANDED_STATE = -1
#: HEARTBEAT.base_mode's armed flag.
SAFETY_ARMED: int = mav.MAV_MODE_FLAG_SAFETY_ARMED


class TelemetryTable:
    """(N,) and (N, 3) columns, one row per link; times are the link clock's [s]."""

    def __init__(self, n: int) -> None:
        self.heartbeat_t_s = np.full(n, -np.inf)
        self.position_t_s = np.full(n, -np.inf)
        self.position_boot_s = np.full(n, -np.inf)
        self.pos_ned_m = np.full((n, 3), np.nan)
        self.vel_ned_m_s = np.full((n, 3), np.nan)
        self.landed_state = np.full(n, NO_LANDED_STATE, np.int64)
        """MAV_LANDED_STATE, NO_LANDED_STATE when none was reported."""
        self.landed_state_t_s = np.full(n, -np.inf)
        self.base_mode = np.zeros(n, np.int64)
        self.custom_mode = np.zeros(n, np.int64)
        self.statustext_count = np.zeros(n, np.int64)
        self.arming_changes = np.zeros(n, np.int64)
        """Heartbeats whose armed flag differed from the one before: a watcher that polls
        between two of them (a disarm and the next arming) still sees both."""

    @property
    def armed(self) -> np.ndarray:
        """(N,) the SAFETY_ARMED flag of each row's last heartbeat."""
        armed: np.ndarray = (self.base_mode & SAFETY_ARMED) != 0
        return armed

    COLUMNS = ("heartbeat_t_s", "position_t_s", "position_boot_s", "pos_ned_m", "vel_ned_m_s",
               "landed_state", "landed_state_t_s", "base_mode", "custom_mode",
               "statustext_count", "arming_changes")

    @classmethod
    def bind(cls, telemetries: Sequence[_Bindable]) -> TelemetryTable:
        """One table for these telemetries, row i for the i-th: each keeps its values."""
        table = cls(len(telemetries))
        for row, telemetry in enumerate(telemetries):
            old, old_row = telemetry.table_row
            for name in cls.COLUMNS:
                getattr(table, name)[row] = getattr(old, name)[old_row]
            telemetry.table_row = (table, row)
        return table


class _Bindable(Protocol):
    table_row: tuple[TelemetryTable, int]


class Column:
    """A dataclass field kept in the owner's TelemetryTable row (``owner.table_row``).

    ``kind``: "time" (float), "vec3" (read as a copy: a holder never sees it change), "int"
    or "landed" (int, or None for NO_LANDED_STATE).
    """

    def __init__(self, kind: str) -> None:
        self.kind = kind
        self.name = ""

    def __set_name__(self, owner: type, name: str) -> None:
        self.name = name

    def __get__(self, obj: Any, owner: type | None = None) -> Any:
        if obj is None:                       # the dataclass default
            return {"time": -math.inf, "vec3": (math.nan,) * 3, "int": 0,
                    "landed": None}[self.kind]
        table, row = obj.table_row
        value = getattr(table, self.name)[row]
        if self.kind == "vec3":
            return value.copy()
        if self.kind == "landed":
            return None if value == NO_LANDED_STATE else int(value)
        return int(value) if self.kind == "int" else float(value)

    def __set__(self, obj: Any, value: Any) -> None:
        if "table_row" not in obj.__dict__:   # the dataclass __init__: a table of one
            obj.table_row = (TelemetryTable(1), 0)
        table, row = obj.table_row
        getattr(table, self.name)[row] = NO_LANDED_STATE if value is None else value
