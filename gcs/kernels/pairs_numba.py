"""In-bound pairs of vehicles, compiled: every unordered pair of present vehicles closer than
gamma, exactly the pairs ``gcs.core.neighbors.pairs_within`` finds (|r|^2 < gamma^2).

All pairs up to ``dense_max`` present vehicles; above, a cell list: cells gamma (1 + 1e-6)
wide (so a pair within gamma is never two cells apart after rounding), vehicles sorted by cell
key and swept with monotone pointers over half the 3x3 stencil. Shared by the compiled kernels:
gcs/kernels/drca_numba.py folds each pair into its state as it finds it (through
:func:`candidate_windows`: 1.4-1.8x faster than a pass over :func:`pair_list`'s arrays, measured
with bench/drca_tick.py at N = 100-10000), gcs/kernels/barrier_numba.py takes the list. ``pos``
is any array whose columns 0 and 1 are north and east.
"""

from __future__ import annotations

import numba
import numpy as np

#: Cells are this much wider than gamma: rounding of x/cell can then never put two vehicles
#: closer than gamma two cells apart (for coordinates below 1e9 gamma).
CELL_GROW = 1.0 + 1e-6
#: A fleet spread over more cells than this per axis is searched densely (no int64 cell key).
MAX_CELLS_PER_AXIS = 2.0**30


@numba.njit(cache=True, nogil=True)
def _cell_order(pos, idx, gamma):
    """Present vehicles sorted by cell key, their keys, and the key stride of one cell row;
    stride 0: the fleet spans too many cells, search densely."""
    m = idx.shape[0]
    x0, y0, x1, y1 = np.inf, np.inf, -np.inf, -np.inf
    for a in range(m):
        x, y = pos[idx[a], 0], pos[idx[a], 1]
        x0, y0, x1, y1 = min(x0, x), min(y0, y), max(x1, x), max(y1, y)
    cell = gamma * CELL_GROW
    if (x1 - x0) / cell >= MAX_CELLS_PER_AXIS or (y1 - y0) / cell >= MAX_CELLS_PER_AXIS:
        return idx, idx, 0
    width = int((y1 - y0) / cell) + 3        # rows never wrap into each other: cy in 1..width-2
    keys = np.empty(m, np.int64)
    for a in range(m):
        cx = int((pos[idx[a], 0] - x0) / cell) + 1
        cy = int((pos[idx[a], 1] - y0) / cell) + 1
        keys[a] = cx * width + cy
    order = np.argsort(keys)
    return idx[order], keys[order], width


@numba.njit(cache=True, nogil=True)
def candidate_windows(pos, present, gamma, dense_max):
    """(idx, win): the present vehicles in search order and, for the a-th of them, the two
    ranges of later positions b (win[a, 0]:win[a, 1] and win[a, 2]:win[a, 3]) whose vehicles
    idx[b] may be within gamma of idx[a]; every unordered pair is in exactly one. Dense: every
    later vehicle. Cell list, half stencil: the rest of the own cell and the next one (keys
    k..k+1), and the three cells of the next row (k+width-1 .. k+width+1); the pointers only
    move forward. The caller tests |r|^2 < gamma^2 (and does its own work with the pair)."""
    idx = np.flatnonzero(present)
    m = idx.shape[0]
    keys, width = idx, 0
    if m > dense_max:
        idx, keys, width = _cell_order(pos, idx, gamma)
    win = np.zeros((m, 4), np.int64)
    end_next, row_lo, row_hi = m if width == 0 else 0, 0, 0
    for a in range(m):
        if width > 0:
            k = keys[a]
            end_next = max(end_next, a + 1)
            while end_next < m and keys[end_next] <= k + 1:
                end_next += 1
            while row_lo < m and keys[row_lo] < k + width - 1:
                row_lo += 1
            row_hi = max(row_hi, row_lo)
            while row_hi < m and keys[row_hi] <= k + width + 1:
                row_hi += 1
        win[a, 0], win[a, 1], win[a, 2], win[a, 3] = a + 1, end_next, row_lo, row_hi
    return idx, win


@numba.njit(cache=True, nogil=True)
def pair_list(pos, present, gamma, dense_max):
    """(lo, hi): the in-bound unordered pairs of present vehicles, lo < hi row indices, in
    the search's order (not sorted)."""
    idx, win = candidate_windows(pos, present, gamma, dense_max)
    gamma_sq = gamma * gamma
    cap = 0                 # every candidate may be a pair: the lists never grow in the loop
    for a in range(idx.shape[0]):
        cap += win[a, 1] - win[a, 0] + win[a, 3] - win[a, 2]
    lo, hi = np.empty(cap, np.int64), np.empty(cap, np.int64)
    count = 0
    for a in range(idx.shape[0]):
        i = idx[a]
        for part in range(2):
            for b in range(win[a, 2 * part], win[a, 2 * part + 1]):
                j = idx[b]
                dx, dy = pos[j, 0] - pos[i, 0], pos[j, 1] - pos[i, 1]
                if dx * dx + dy * dy < gamma_sq:
                    lo[count], hi[count] = min(i, j), max(i, j)
                    count += 1
    return lo[:count], hi[:count]
