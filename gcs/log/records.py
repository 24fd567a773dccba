"""Build flight-log records from what a control tick computed (shared by sim and daemon)."""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from gcs.core.command import CommandOutput
from gcs.core.drca import MODE_NAMES
from gcs.core.params import DrcaParams


def tick_record(out: CommandOutput, pos_ned_m: np.ndarray, vel_ned_m_s: np.ndarray,
                present: np.ndarray, phase: tuple[str, ...] | list[str]) -> dict[str, Any]:
    """The /drca/tick record of one tick for N vehicles (fields of flightlog.TICK_FIELDS)."""
    res = out.drca
    return {
        "pos_ned_m": pos_ned_m,
        "vel_ned_m_s": vel_ned_m_s,
        "vel_des_ned_m_s": out.vel_des_ned_m_s,
        "u_d_ne_m_s2": out.u_d_ne_m_s2,
        "u_ne_m_s2": res.u_ne_m_s2,
        "dv_add_ned_m_s": out.dv_add_ned_m_s,
        "setpoint_vel_ned_m_s": out.setpoint_vel_ned_m_s,
        "setpoint_acc_ned_m_s2": out.setpoint_acc_ned_m_s2,
        "p_plus": res.p_plus,
        "p_minus": res.p_minus,
        "in_bound": res.in_bound,
        "conflict": res.conflict,
        "collision": res.collision,
        "present": np.asarray(present, bool),
        "mode": [MODE_NAMES[m] for m in res.mode],
        "phase": list(phase),
    }


def params_record(params: DrcaParams) -> dict[str, Any]:
    """DrcaParams as a JSON-ready dict (geofence nested or None)."""
    return dataclasses.asdict(params)
