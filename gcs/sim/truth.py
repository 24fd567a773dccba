"""Grading a networked run on the truth: where sitl-mock's vehicles really were.

The daemon's own metrics come from its belief (its fused state). A wrong belief (a spoofed link,
a frozen mocap body) can hide a real collision, so the networked simulation also reads
sitl-mock's truth log (drca_common/truth_log.py) and computes the same separation metrics from
it. The run counts as completed only when the belief and the truth agree: the same number of
collisions, and minimum separations within TRUTH_TOLERANCE_M (docs/sitl_mock.md).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from drca_common.truth_log import Truth
from gcs.core.fleet_state import airborne
from gcs.core.separation import SeparationTracker

#: Believed and true minimum separation may differ this much before the run fails [m]: mocap
#: noise (0.5 mm), its latency (10 ms at up to 2.5 m/s closing speed: 25 mm) and the daemon's
#: 20 ms tick against the simulator's 10 ms (50 mm), with margin.
TRUTH_TOLERANCE_M = 0.25


def grade_truth(truth: Truth, sys_ids: list[int], d_sep_m: float, radius_m: float
                ) -> dict[str, Any]:
    """``true_collisions``, ``true_min_separation_m`` (None without an airborne pair)."""
    cols = [truth.sys_id.index(s) for s in sys_ids]
    tracker = SeparationTracker(len(cols), d_sep_m, radius_m=radius_m)
    none = np.zeros(len(cols), bool)
    for pos in truth.pos_ned_m[:, cols]:
        tracker.update(pos[:, :2], airborne(pos), none, none)
    sep = tracker.min_separation_m
    return {"true_collisions": tracker.collisions,
            "true_min_separation_m": sep if math.isfinite(sep) else None}


def belief_agrees(summary: dict[str, Any]) -> bool:
    """Whether the daemon's metrics match the truth's within TRUTH_TOLERANCE_M."""
    if summary["collisions"] != summary["true_collisions"]:
        return False
    believed, true = summary["min_separation_m"], summary["true_min_separation_m"]
    if believed is None or true is None:
        return believed is None and true is None
    return bool(abs(believed - true) <= TRUTH_TOLERANCE_M)
