"""Separation metrics over a run: collisions, minimum separation and margin, conflict re-entries.

Fed one snapshot per tick; pure numpy. Only vehicles marked present (airborne) count: two
vehicles on their pads are not a collision.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from gcs.core.neighbors import pairs_within


@dataclass
class SeparationTracker:
    """Accumulates separation metrics for N vehicles with pair separation d_sep_m.

    ``radius_m`` bounds the pair search (pairs farther apart than it cannot set a new minimum
    below it, so min_separation_m is exact whenever it is below radius_m).
    """

    n_vehicles: int
    d_sep_m: float
    radius_m: float
    collisions: int = 0
    """Pair collisions, each counted once per encounter (rising edge of |r| < d_sep)."""
    min_separation_m: float = np.inf
    conflict_reentries: int = 0
    """Times a vehicle re-entered conflict while staying in bound after it had left conflict."""
    colliding_pairs: set[tuple[int, int]] = field(default_factory=set)
    _prev_conflict: np.ndarray | None = None
    _deconflicted: np.ndarray | None = None

    @property
    def min_margin_m(self) -> float:
        """Minimum separation minus d_sep [m]; negative means a collision happened."""
        return self.min_separation_m - self.d_sep_m

    def update(self, pos_ne_m: np.ndarray, present: np.ndarray, in_bound: np.ndarray,
               conflict: np.ndarray) -> list[tuple[int, int]]:
        """Add one snapshot; returns the pairs (i < j) that started colliding this tick."""
        i_idx, j_idx = pairs_within(pos_ne_m, self.radius_m, present)
        keep = i_idx < j_idx
        i_idx, j_idx = i_idx[keep], j_idx[keep]
        dist = np.linalg.norm(pos_ne_m[j_idx] - pos_ne_m[i_idx], axis=1)
        if dist.size:
            self.min_separation_m = min(self.min_separation_m, float(dist.min()))
        hit = dist < self.d_sep_m
        now = {(int(a), int(b)) for a, b in zip(i_idx[hit], j_idx[hit], strict=True)}
        started = sorted(now - self.colliding_pairs)
        self.collisions += len(started)
        self.colliding_pairs = now
        self._count_reentries(np.asarray(in_bound, bool), np.asarray(conflict, bool))
        return started

    def _count_reentries(self, in_bound: np.ndarray, conflict: np.ndarray) -> None:
        if self._prev_conflict is None:
            self._prev_conflict = np.zeros(self.n_vehicles, bool)
            self._deconflicted = np.zeros(self.n_vehicles, bool)
        assert self._deconflicted is not None
        left = self._prev_conflict & ~conflict & in_bound
        entered = ~self._prev_conflict & conflict
        self.conflict_reentries += int(np.count_nonzero(entered & self._deconflicted))
        self._deconflicted = (self._deconflicted | left) & in_bound
        self._prev_conflict = conflict.copy()
