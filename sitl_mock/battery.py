"""Battery model of one vehicle: charge drains with thrust. Pure; time enters as dt_s.

Current = idle current when armed on the ground, else ``hover_current_a * thrust_ratio**1.5``
(thrust_ratio = |a - g| / g: 1 in hover). Cell voltage falls linearly from 4.2 V (full) to
3.5 V (empty), minus the sag across the internal resistance. Good enough for failsafe tests;
not a LiPo discharge curve.
"""

from __future__ import annotations

from dataclasses import dataclass

CELL_FULL_V = 4.2
CELL_EMPTY_V = 3.5


@dataclass(slots=True)
class Battery:
    """State of charge of one pack (mutable: one per vehicle)."""

    capacity_mah: float = 5000.0
    """Usable capacity [mAh]."""
    n_cells: int = 4
    hover_current_a: float = 14.0
    """Current in hover [A]."""
    idle_current_a: float = 1.0
    """Current when armed and idle on the ground [A]; 0.2 A when disarmed (electronics)."""
    resistance_ohm: float = 0.02
    """Pack internal resistance [ohm]."""
    consumed_mah: float = 0.0
    current_a: float = 0.0

    def step(self, thrust_ratio: float, armed: bool, on_ground: bool, dt_s: float) -> None:
        """Drain for dt_s at the current set by thrust (ratio 1 = hover)."""
        if not armed:
            self.current_a = 0.2
        elif on_ground:
            self.current_a = self.idle_current_a
        else:
            self.current_a = self.hover_current_a * max(thrust_ratio, 0.0) ** 1.5
        self.consumed_mah += self.current_a * dt_s / 3.6

    @property
    def remaining(self) -> float:
        """Remaining charge [0..1]."""
        if self.capacity_mah <= 0:
            return 0.0
        return min(1.0, max(0.0, 1.0 - self.consumed_mah / self.capacity_mah))

    @property
    def remaining_mah(self) -> float:
        """Remaining capacity [mAh]."""
        return max(0.0, self.capacity_mah - self.consumed_mah)

    @property
    def voltage_v(self) -> float:
        """Loaded pack voltage [V]."""
        cell = CELL_EMPTY_V + (CELL_FULL_V - CELL_EMPTY_V) * self.remaining
        return max(0.0, self.n_cells * cell - self.current_a * self.resistance_ohm)
