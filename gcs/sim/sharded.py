"""Grading sharded simulations on truth: the border between shards (docs/sharding.md).

Each shard's ``drca-gcs sim`` has its own sitl-mock and truth log; a vehicle of one shard never
meets one of another inside a simulator. :func:`grade_border` puts the logs on one time axis
(their headers' ``t0_unix_s``), resamples every shard onto the first one's records, and takes the
true horizontal distance of every pair of airborne vehicles of *different* shards.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from drca_common.truth_log import Truth, read_truth
from gcs.core.fleet_state import AIRBORNE_ALT_M

#: Records graded at a time (memory: chunk x N_a x N_b distances).
CHUNK_RECORDS = 256


def _resample(truth: Truth, at_unix_s: np.ndarray) -> np.ndarray:
    """(T, N, 3) positions at the given wall-clock times (linear; NaN outside the log)."""
    t = truth.unix_s()
    flat = truth.pos_ned_m.reshape(len(t), -1)
    out = np.stack([np.interp(at_unix_s, t, flat[:, k], left=np.nan, right=np.nan)
                    for k in range(flat.shape[1])], axis=1)
    return out.reshape(len(at_unix_s), *truth.pos_ned_m.shape[1:])


def grade_border(truth_paths: dict[str, Path], d_sep_m: float) -> dict[str, Any]:
    """True separation across shard borders: the minimum over every pair of airborne vehicles
    of different shards, and the pairs that came closer than ``d_sep_m``
    (``[[shard, sys_id], [shard, sys_id]]``)."""
    names = list(truth_paths)
    truths = {name: read_truth(Path(p).read_bytes()) for name, p in truth_paths.items()}
    at = truths[names[0]].unix_s()
    pos = {name: _resample(truth, at) for name, truth in truths.items()}
    best, below = np.inf, set()
    for a_i, a in enumerate(names):
        for b in names[a_i + 1:]:
            for k in range(0, len(at), CHUNK_RECORDS):
                pa, pb = pos[a][k:k + CHUNK_RECORDS], pos[b][k:k + CHUNK_RECORDS]
                up = ((-pa[:, :, None, 2] > AIRBORNE_ALT_M)
                      & (-pb[:, None, :, 2] > AIRBORNE_ALT_M))
                with np.errstate(invalid="ignore"):
                    d = np.linalg.norm(pa[:, :, None, :2] - pb[:, None, :, :2], axis=3)
                d = np.where(up, d, np.inf)
                best = min(best, float(d.min(initial=np.inf)))
                for i, j in zip(*np.nonzero((d < d_sep_m).any(axis=0)), strict=True):
                    below.add(((a, truths[a].sys_id[i]), (b, truths[b].sys_id[j])))
    return {"true_border_min_separation_m": round(best, 4) if np.isfinite(best) else None,
            "true_border_pairs_below_d_sep": [[list(x), list(y)] for x, y in sorted(below)]}
