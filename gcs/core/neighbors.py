"""Directed pairs of vehicles closer than a radius, without forming all N^2 pairs for large N.

Small fleets use dense broadcasting; large ones a uniform grid of cell size ``radius``, so the
work grows with the number of close pairs, not with N^2. Both return the same pairs.
"""

from __future__ import annotations

import numpy as np

#: Up to this many vehicles the dense (N, N) test is cheaper than the grid (measured on a 3 m
#: grid, gamma 9 m: 100 vehicles 0.05 ms dense vs 0.20 ms grid). Above about 112 an (N, N)
#: float array passes 100 KB and numpy's temporaries come from fresh mmap'd pages (glibc's
#: threshold, 128 KB): 128 vehicles 0.33 ms dense vs 0.23 ms grid.
DENSE_MAX_N = 112

_OFFSETS = tuple((dx, dy) for dx in (-1, 0, 1) for dy in (-1, 0, 1))


def pairs_within(pos_m: np.ndarray, radius_m: float,
                 present: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Directed pairs (i, j), i != j, with |pos_j - pos_i| < radius_m.

    pos_m: (N, 2) [m]; rows are vehicles. present: (N,) bool; absent vehicles are in no pair.
    Returns I, J: (M,) int64, every unordered pair appearing in both directions, sorted by (I, J).
    """
    n = pos_m.shape[0]
    idx = np.arange(n) if present is None else np.flatnonzero(present)
    pts = pos_m[idx]
    if len(idx) <= DENSE_MAX_N:
        i_loc, j_loc = _dense(pts, radius_m)
        return idx[i_loc], idx[j_loc]      # row-major nonzero, idx increasing: sorted
    i_loc, j_loc = _grid(pts, radius_m)
    i_all, j_all = idx[i_loc], idx[j_loc]
    order = np.argsort(i_all * n + j_all, kind="stable")
    return i_all[order], j_all[order]


def _dense(pts: np.ndarray, radius_m: float) -> tuple[np.ndarray, np.ndarray]:
    # |r|^2 as dx dx + dy dy on (N, N) arrays: 3-4x einsum over an (N, N, 2) difference at
    # N = 100, the same float operations (the compiled kernels' too)
    dx = pts[None, :, 0] - pts[:, None, 0]
    dy = pts[None, :, 1] - pts[:, None, 1]
    mask = dx * dx + dy * dy < radius_m * radius_m
    np.fill_diagonal(mask, False)
    i_loc, j_loc = np.nonzero(mask)
    return i_loc.astype(np.int64), j_loc.astype(np.int64)


def _grid(pts: np.ndarray, radius_m: float) -> tuple[np.ndarray, np.ndarray]:
    cell = np.floor(pts / radius_m).astype(np.int64)
    cell -= cell.min(axis=0) - 1  # keep every neighbour cell index >= 0
    width = int(cell[:, 1].max()) + 2
    key = cell[:, 0] * width + cell[:, 1]
    order = np.argsort(key, kind="stable")
    sorted_key = key[order]
    i_parts, j_parts = [], []
    for dx, dy in _OFFSETS:
        target = key + dx * width + dy
        start = np.searchsorted(sorted_key, target, side="left")
        count = np.searchsorted(sorted_key, target, side="right") - start
        total = int(count.sum())
        if total == 0:
            continue
        i_rep = np.repeat(np.arange(len(pts)), count)
        first = np.repeat(np.cumsum(count) - count, count)
        j_rep = order[np.repeat(start, count) + np.arange(total) - first]
        i_parts.append(i_rep)
        j_parts.append(j_rep)
    if not i_parts:
        return np.empty(0, np.int64), np.empty(0, np.int64)
    i_cand = np.concatenate(i_parts)
    j_cand = np.concatenate(j_parts)
    dx = pts[j_cand, 0] - pts[i_cand, 0]
    dy = pts[j_cand, 1] - pts[i_cand, 1]
    keep = (i_cand != j_cand) & (dx * dx + dy * dy < radius_m * radius_m)
    return i_cand[keep], j_cand[keep]
