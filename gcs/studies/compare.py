"""Method comparison: every encounter flown in lockstep with every avoidance method.

Same vehicle model (quadrotor, 4 physics substeps), same 50 Hz tick, same DrcaParams (the
mission's, thesis Table 6.1 by default: d_sep 1 m, s_max 1.25 m/s, u_max 5.66 m/s^2, gamma 6 m)
for DRCA, ORCA (radius d_sep/2, gcs/sim/orca.py) and no avoidance. One row per run: the lockstep
summary (collisions once per pair encounter, minimum separation, cone re-entries, compute time per
tick) and the study metrics of gcs/studies/metrics.py.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from gcs.checks import params_for_mission
from gcs.core.params import DrcaParams
from gcs.errors import GcsError
from gcs.mission import Mission
from gcs.sim.lockstep import SimOptions, run_lockstep
from gcs.studies.encounters import Encounter
from gcs.studies.metrics import METRIC_NAMES, StudyRecorder, goals_of

#: Method names of the comparison: lockstep method and DRCA command path.
METHODS: dict[str, tuple[str, str]] = {
    "drca": ("drca", "velocity"),       # as the thesis flew it: Boeing additive velocity, gain dt
    "drca_acc": ("drca", "acceleration"),  # the thesis's proposed fix: acceleration setpoints
    "drca_barrier": ("drca", "velocity"),      # the safety-barrier maneuver (docs/drca.md)
    "drca_barrier_acc": ("drca", "acceleration"),
    "drca_atl": ("drca", "velocity"),          # the thesis's all-turn-left, whatever the default
    "drca_atl_acc": ("drca", "acceleration"),
    "orca": ("orca", "velocity"),
    "none": ("none", "velocity"),
}
#: DRCA methods that fly a given maneuver (the others fly the params' own).
MANEUVER_OF = {"drca_barrier": "barrier", "drca_barrier_acc": "barrier",
               "drca_atl": "all_turn_left", "drca_atl_acc": "all_turn_left"}
DEFAULT_METHODS = ("drca", "orca", "none")
SUMMARY_NAMES = ("completed", "duration_s", "collisions", "min_separation_m", "min_margin_m",
                 "conflict_reentries", "max_speed_m_s", "compute_ms_mean", "compute_ms_median",
                 "compute_ms_p99")
#: Every column of a result row, in order.
COLUMNS = ("encounter", "set", "method", "vehicles", "seed", *SUMMARY_NAMES, *METRIC_NAMES,
           "failed")


@dataclass(frozen=True)
class Run:
    """One flown run: its row and its decimated trace (K, N, 2) [m; NE] for plots."""

    row: dict[str, Any]
    trace_ne_m: np.ndarray
    goals_ne_m: np.ndarray


def fly(encounter: Encounter, method: str, *, params: DrcaParams | None = None,
        options: SimOptions | None = None) -> Run:
    """Fly one encounter with one method (see :func:`fly_mission`)."""
    run = fly_mission(encounter.mission, method, params=params, options=options)
    run.row.update(encounter=encounter.name, set=encounter.set_name, seed=encounter.seed)
    return run


def fly_mission(mission: Mission, method: str, *, params: DrcaParams | None = None,
                options: SimOptions | None = None) -> Run:
    """Fly a mission with one method of METHODS; ``options`` may set the path (of "drca"),
    delay, duration, ORCA horizon.

    ``params`` default to the mission's (params_for_mission). Raises GcsError for bad input.
    """
    if method not in METHODS:
        raise GcsError(f"unknown method {method!r} (known: {', '.join(METHODS)})")
    params = params or params_for_mission(mission)
    if method in MANEUVER_OF:
        params = dataclasses.replace(params, maneuver=MANEUVER_OF[method])
    goals = goals_of(mission)
    recorder = StudyRecorder(goals, params.tick_s, radius_m=params.gamma_m)
    sim_method, path = METHODS[method]
    opts = dataclasses.replace(options or SimOptions(), method=sim_method, observer=recorder)
    if sim_method == "drca" and method != "drca":
        opts = dataclasses.replace(opts, path=path)
    summary = run_lockstep(mission, params, options=opts).to_json()
    row: dict[str, Any] = {"encounter": mission.name, "set": "", "method": method,
                           "vehicles": len(mission.vehicles), "seed": None}
    row |= {k: summary[k] for k in SUMMARY_NAMES}
    row |= recorder.result()
    row["failed"] = summary["failed"]
    return Run(row, recorder.trace_array(), goals.goal_ne_m)


def run_all(encounters: Sequence[Encounter], methods: Sequence[str], *,
            options: SimOptions | None = None,
            progress: Callable[[str], None] | None = None) -> list[Run]:
    """Every encounter with every method, in that order."""
    runs = []
    for enc in encounters:
        for method in methods:
            run = fly(enc, method, options=options)
            runs.append(run)
            if progress is not None:
                r = run.row
                progress(f"{enc.name:24s} {method:5s} collisions {r['collisions']:3d} "
                         f"min sep {_fmt(r['min_separation_m'], 2)} m  "
                         f"arrived 6x {_fmt(r['arrived_6x'], 2)}  "
                         f"tick {_fmt(r['compute_ms_median'], 3)} ms")
    return runs


def _fmt(value: Any, digits: int) -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "-"
    if isinstance(value, str):
        return value
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, int):
        return str(value)
    return f"{value:.{digits}f}"


TABLE = (("encounter", "encounter", 0), ("method", "method", 0), ("N", "vehicles", 0),
         ("collisions", "collisions", 0), ("min sep [m]", "min_separation_m", 2),
         ("arrived 2x", "arrived_2x", 2), ("arrived 6x", "arrived_6x", 2),
         ("deadlocks", "deadlocks", 0), ("time / T", "time_ratio", 2),
         ("extra path", "extra_path", 3), ("effort [m/s]", "effort_m_s", 2),
         ("wrong side", "wrong_side", 0), ("reversals", "reversals", 1),
         ("cone re-entries", "conflict_reentries", 0),
         ("tick median [ms]", "compute_ms_median", 3), ("tick p99 [ms]", "compute_ms_p99", 3))


def markdown_table(rows: Sequence[dict[str, Any]]) -> str:
    """The findings table, one line per run."""
    head = "| " + " | ".join(h for h, _, _ in TABLE) + " |"
    rule = "|" + "|".join("---" if d == 0 and k in ("encounter", "method") else "---:"
                          for _, k, d in TABLE) + "|"
    lines = [head, rule]
    for row in rows:
        lines.append("| " + " | ".join(_fmt(row[k], d) for _, k, d in TABLE) + " |")
    return "\n".join(lines)
