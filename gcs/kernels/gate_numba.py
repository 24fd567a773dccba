"""The plausibility gate's position tests (gcs.core.plausibility), compiled, for the kernels that
gate samples one row at a time: the fusion (fusion_numba) and the mocap ingest (mocap_numba).

Scalars in, not row views: in numba a view per row costs more than the row's arithmetic.
``limits`` is :meth:`gcs.core.plausibility.Plausibility.limits`: (horizontal_m, up_min_m,
up_max_m, max_speed_m_s, jump_slack_m).
"""

from __future__ import annotations

import math

import numba
import numpy as np


@numba.njit(cache=True)
def position_ok(p0: float, p1: float, p2: float, limits: np.ndarray) -> bool:
    """Plausibility.position_ok for one NED position: finite and inside the volume."""
    return (math.isfinite(p0) and math.isfinite(p1) and math.isfinite(p2)
            and abs(p0) <= limits[0] and abs(p1) <= limits[0]
            and -p2 >= limits[1] and -p2 <= limits[2])


@numba.njit(cache=True)
def jump_ok(p0: float, p1: float, p2: float, l0: float, l1: float, l2: float, dt_s: float,
            limits: np.ndarray) -> bool:
    """Plausibility.jump_ok for one sample: no further from the last accepted position (l) than
    max_speed_m_s |dt_s| + jump_slack_m; true where the last position or dt_s is unknown."""
    if not (math.isfinite(l0) and math.isfinite(l1) and math.isfinite(l2)
            and math.isfinite(dt_s)):
        return True
    d0, d1, d2 = p0 - l0, p1 - l1, p2 - l2
    return math.sqrt(d0 * d0 + d1 * d1 + d2 * d2) <= limits[3] * abs(dt_s) + limits[4]
