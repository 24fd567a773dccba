"""Flight log -> CSV, one row per vehicle per tick.

Column names are a contract (docs/flight_log.md): add columns, never rename them.
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from gcs.log.flightlog import FlightLog

#: (column, field, component) — component None for scalar fields.
COLUMNS: tuple[tuple[str, str, int | None], ...] = (
    ("north_m", "pos_ned_m", 0), ("east_m", "pos_ned_m", 1), ("down_m", "pos_ned_m", 2),
    ("vn_m_s", "vel_ned_m_s", 0), ("ve_m_s", "vel_ned_m_s", 1), ("vd_m_s", "vel_ned_m_s", 2),
    ("des_vn_m_s", "vel_des_ned_m_s", 0), ("des_ve_m_s", "vel_des_ned_m_s", 1),
    ("u_n_m_s2", "u_ne_m_s2", 0), ("u_e_m_s2", "u_ne_m_s2", 1),
    ("sp_vn_m_s", "setpoint_vel_ned_m_s", 0), ("sp_ve_m_s", "setpoint_vel_ned_m_s", 1),
    ("in_bound", "in_bound", None), ("conflict", "conflict", None),
)
#: Columns after ``mode`` (added, never renamed).
EXTRA_COLUMNS: tuple[tuple[str, str, int | None], ...] = (
    ("des_vd_m_s", "vel_des_ned_m_s", 2),
    ("ud_n_m_s2", "u_d_ne_m_s2", 0), ("ud_e_m_s2", "u_d_ne_m_s2", 1),
    ("dv_add_n_m_s", "dv_add_ned_m_s", 0), ("dv_add_e_m_s", "dv_add_ned_m_s", 1),
    ("sp_vd_m_s", "setpoint_vel_ned_m_s", 2),
    ("sp_an_m_s2", "setpoint_acc_ned_m_s2", 0), ("sp_ae_m_s2", "setpoint_acc_ned_m_s2", 1),
    ("p_plus_t", "p_plus", 0), ("p_plus_n", "p_plus", 1),
    ("p_minus_t", "p_minus", 0), ("p_minus_n", "p_minus", 1),
    ("collision", "collision", None), ("present", "present", None),
)
#: Columns after ``phase, source`` (added, never renamed); source and age_s are empty for lockstep.
TAIL_COLUMNS: tuple[tuple[str, str, int | None], ...] = (
    ("age_s", "age_s", None), ("dv_add_d_m_s", "dv_add_ned_m_s", 2),
    ("sp_ad_m_s2", "setpoint_acc_ned_m_s2", 2),
)
BOOL_FIELDS = {"in_bound", "conflict", "collision", "present"}


def header() -> list[str]:
    return (["t_s", "vehicle"] + [c for c, _, _ in COLUMNS] + ["mode"]
            + [c for c, _, _ in EXTRA_COLUMNS] + ["phase", "source"]
            + [c for c, _, _ in TAIL_COLUMNS])


def _cell(log: FlightLog, field: str, comp: int | None, k: int, i: int) -> str:
    value = log.fields[field][k, i] if comp is None else log.fields[field][k, i, comp]
    if not np.isfinite(value):
        return ""
    if field in BOOL_FIELDS:
        return "1" if value else "0"
    return f"{value:.6g}"


def write_csv(log: FlightLog, out: str | Path) -> int:
    """Write the CSV; returns the number of data rows."""
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    ids = log.vehicle_ids
    rows = 0
    with open(out, "w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(header())
        for k, t_s in enumerate(log.t_s):
            for i, sys_id in enumerate(ids):
                writer.writerow(
                    [f"{t_s:.3f}", sys_id]
                    + [_cell(log, f, c, k, i) for _, f, c in COLUMNS]
                    + [log.labels["mode"][k, i]]
                    + [_cell(log, f, c, k, i) for _, f, c in EXTRA_COLUMNS]
                    + [log.labels["phase"][k, i], log.labels["source"][k, i]]
                    + [_cell(log, f, c, k, i) for _, f, c in TAIL_COLUMNS])
                rows += 1
    return rows
