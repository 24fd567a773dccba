"""What "a compiled kernel computes what the reference does" means, for every kernel's tests:
every float field of DrcaResult to 1e-9, every flag and mode exactly, the same pair count."""

from __future__ import annotations

import numpy as np
from hypothesis import strategies as st

from gcs.core import drca

FLOAT_FIELDS = ("u_ne_m_s2", "p_plus", "p_minus", "u_d_box_ne_m_s2", "nearest_m")
EXACT_FIELDS = ("mode", "in_bound", "conflict", "collision", "infeasible")


def assert_same(ref: drca.DrcaResult, out: drca.DrcaResult) -> None:
    for name in FLOAT_FIELDS:
        np.testing.assert_allclose(getattr(out, name), getattr(ref, name), rtol=0, atol=1e-9,
                                   err_msg=name)
    for name in EXACT_FIELDS:
        np.testing.assert_array_equal(getattr(out, name), getattr(ref, name), err_msg=name)
    assert out.n_pairs == ref.n_pairs


def floats(lo: float, hi: float) -> st.SearchStrategy[float]:
    return st.floats(lo, hi, allow_nan=False, width=64)
