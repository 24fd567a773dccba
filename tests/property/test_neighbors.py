"""gcs.core.neighbors.pairs_within finds exactly the directed pairs closer than the radius, sorted
by (i, j), on both of its paths (dense up to DENSE_MAX_N present vehicles, the grid above)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from gcs.core import neighbors


def brute_force(pos: np.ndarray, radius_m: float, present: np.ndarray) -> set[tuple[int, int]]:
    n = len(pos)
    return {(i, j) for i in range(n) for j in range(n) if i != j and present[i] and present[j]
            and (pos[j, 0] - pos[i, 0]) ** 2 + (pos[j, 1] - pos[i, 1]) ** 2 < radius_m ** 2}


@settings(max_examples=300, deadline=None)
@given(st.integers(1, 40).flatmap(lambda n: st.tuples(
           arrays(float, (n, 2), elements=st.integers(-12, 12).map(lambda k: 0.5 * k)),
           arrays(bool, n))),
       st.sampled_from([1.0, 1.5, 6.0]), st.booleans())
def test_both_paths_find_exactly_the_close_pairs_sorted(fleet, radius_m, dense):
    """On a 0.5 m lattice: coincident vehicles, pairs exactly at the radius (not in it)."""
    pos, present = fleet
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(neighbors, "DENSE_MAX_N", 1000 if dense else 0)
        i_idx, j_idx = neighbors.pairs_within(pos, radius_m, present)
    assert set(zip(i_idx.tolist(), j_idx.tolist(), strict=True)) == \
        brute_force(pos, radius_m, present)
    keys = i_idx * len(pos) + j_idx
    assert (np.diff(keys) > 0).all() and i_idx.dtype == np.int64 == j_idx.dtype
