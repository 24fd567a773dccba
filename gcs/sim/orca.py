"""ORCA (RVO2, PyPI ``pyrvo``) as the comparison avoidance method of the lockstep simulation.

ORCA is driven the way RVO2 is meant to be driven (set preferred velocities, ``do_step``, read the
new velocities), once per control tick from the same frozen snapshot DRCA sees:

* one RVO2 agent per mission vehicle, created on the first tick; every tick each agent gets the
  vehicle's measured horizontal position and velocity [m, m/s; (north, east)] and, as preferred
  velocity, the mission's desired horizontal velocity v_d (the waypoint tracker's output);
* ORCA's new velocity becomes the vehicle's horizontal velocity setpoint, flown through the same
  quadrotor model as DRCA's (RVO2 moves its own copy of the agents in ``do_step``; that copy is
  overwritten by the measured state on the next tick);
* vehicles that are not present (on the ground, below the airborne height) are parked far away,
  :data:`PARKING_M` apart from each other and from the flight area, so that they are nobody's
  neighbour; their ORCA output is ignored;
* vehicles with ``drca => 0`` (non-cooperative) are agents too, so the others see them, but
  their ORCA output is ignored: they fly v_d. ORCA assumes every neighbour takes half of the
  avoidance (reciprocity); against a non-cooperative vehicle that assumption is false, which is
  ORCA's documented weakness, not something this adapter hides.

Parameters, chosen to match DRCA's (docs/studies.md): radius = d_sep/2 (two agents touch at
d_sep), max speed = s_max, neighbour distance = gamma (ORCA ignores vehicles beyond gamma, as DRCA
does), time step = the control tick, at most :data:`MAX_NEIGHBORS` neighbours per agent (as
bench/drca_tick.py). The rest follows RVO2's own antipodal-circle example (examples/Circle.cpp):
time horizon :data:`TIME_HORIZON_S` = 10 s, and every tick each preferred velocity is perturbed
by up to :data:`PREF_PERTURBATION_M_S` = 1e-4 m/s in a random direction (seeded) "to avoid
deadlocks due to perfect symmetry". Without the perturbation ORCA stops dead in front of the
exactly head-on static obstacle of thesis scenario 3; with a horizon of 2 s (the one that makes
ORCA react at exactly DRCA's range for a head-on pair at s_max, (gamma - d_sep) / (2 s_max)) or
5 s it jams in the antipodal circles (measured: ``drca-gcs sweep ... --param orca_tau=...``,
docs/studies.md). ``SimOptions.orca_time_horizon_s`` sets the horizon.

pyrvo is imported here, lazily, and nowhere else in gcs.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from gcs.core.params import DrcaParams

#: Neighbours considered per agent (RVO2's maxNeighbors; the examples use 10).
MAX_NEIGHBORS = 32
#: Default time horizon, for agents and obstacles alike [s] (RVO2's Circle example).
TIME_HORIZON_S = 10.0
#: Largest random perturbation of a preferred velocity per tick [m/s] (RVO2's examples).
PREF_PERTURBATION_M_S = 1.0e-4
#: Where absent vehicles are parked, and how far apart [m]. Far beyond any flight area.
PARKING_M = 1.0e5


class OrcaAvoider:
    """ORCA for N vehicles; :meth:`step` maps one snapshot to new horizontal velocities."""

    def __init__(self, n_vehicles: int, params: DrcaParams, *,
                 time_horizon_s: float = TIME_HORIZON_S,
                 rng: np.random.Generator | None = None) -> None:
        import pyrvo  # lazy: only ORCA runs need the binding

        if not (np.isfinite(time_horizon_s) and time_horizon_s > 0):
            raise ValueError(f"time_horizon_s must be finite and > 0, got {time_horizon_s}")
        horizon_s = float(time_horizon_s)
        self._sim: Any = pyrvo.RVOSimulator(
            params.tick_s, params.gamma_m, MAX_NEIGHBORS, horizon_s, horizon_s,
            params.d_sep_m / 2.0, params.s_max_m_s)
        self._parking = _parking_positions(n_vehicles)
        for p in self._parking.tolist():
            self._sim.add_agent(tuple(p))
        self.n_vehicles = n_vehicles
        self._rng = rng if rng is not None else np.random.default_rng(0)

    def step(self, pos_ne_m: np.ndarray, vel_ne_m_s: np.ndarray, pref_vel_ne_m_s: np.ndarray,
             *, present: np.ndarray) -> np.ndarray:
        """ORCA's new velocity for every vehicle, (N, 2) [m/s; NE].

        pos_ne_m, vel_ne_m_s, pref_vel_ne_m_s: (N, 2); present: (N,) bool. Absent vehicles get
        their preferred velocity back (they are parked, not simulated). The perturbation of the
        preferred velocities comes from the avoider's seeded generator (same run, same result).
        """
        present = np.asarray(present, bool)
        pos = np.where(present[:, None], pos_ne_m, self._parking)
        vel = np.where(present[:, None], vel_ne_m_s, 0.0)
        angle = self._rng.uniform(0.0, 2.0 * np.pi, self.n_vehicles)
        size = self._rng.uniform(0.0, PREF_PERTURBATION_M_S, self.n_vehicles)
        nudge = size[:, None] * np.stack([np.cos(angle), np.sin(angle)], axis=1)
        pref = np.where(present[:, None], pref_vel_ne_m_s + nudge, 0.0)
        sim = self._sim
        for k, (p, v, w) in enumerate(zip(pos.tolist(), vel.tolist(), pref.tolist(),
                                          strict=True)):
            sim.set_agent_position(k, tuple(p))
            sim.set_agent_velocity(k, tuple(v))
            sim.set_agent_pref_velocity(k, tuple(w))
        sim.do_step()
        new = np.array([sim.get_agent_velocity(k).to_tuple() for k in range(self.n_vehicles)],
                       dtype=float).reshape(self.n_vehicles, 2)
        # A non-finite velocity would be a binding fault: fall back to the preferred velocity.
        new = np.where(np.isfinite(new), new, pref_vel_ne_m_s)
        return np.where(present[:, None], new, pref_vel_ne_m_s)


def _parking_positions(n: int) -> np.ndarray:
    """(N, 2) parking spots on a line far from the origin, PARKING_M apart [m]."""
    return np.stack([np.full(n, PARKING_M), PARKING_M * (1.0 + np.arange(n))], axis=1)
