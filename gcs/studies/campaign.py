"""Seeded random-encounter campaign: many small encounters flown side by side, vectorized.

Each encounter: 2-30 vehicles (uniform), starts at rest and pairwise >= 2 d_sep apart (so
conflict-free), random goals pairwise >= 2 d_sep apart and a trip of at least a third of the
square's side (4 m sqrt(N), as encounters.random_pairs), and with probability 1/2 one to three
hovering non-cooperative vehicles (DRCA off) placed >= 2 d_sep from every start and goal. A batch
packs many encounters on a grid ENCOUNTER_SPACING_M apart (far beyond gamma: they never
interact) and flies them together on the quadrotor model (drca_common.dynamics, 4 physics
substeps per 50 Hz tick) through the command path, airborne from the start; an encounter
leaves the batch once it is done. Guidance: v_d points
at the goal at the encounter's speed, slowing linearly inside 1 m.

Per encounter: collisions (a pair of its vehicles ever closer than d_sep), arrival of every
mover within 6 T_i (T_i its straight-line time), and for those that do not arrive the cause:
``infeasible`` (some tick of it had no feasible filter) or ``deadlock`` (stuck: slower than
0.05 m/s at the end). An encounter ends when every mover arrived or at 6 T_max (its own).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from drca_common.dynamics import Command, QuadParams, QuadState, set_armed, step_quad
from gcs.core.command import run_path
from gcs.core.neighbors import pairs_within
from gcs.core.params import DrcaParams

ENCOUNTER_SPACING_M = 200.0
ARRIVE_RADIUS_M = 0.3
SLOW_RADIUS_M = 1.0
STUCK_SPEED_M_S = 0.05
SPEED_M_S = 1.0
ALT_M = 1.0


@dataclass(frozen=True, slots=True)
class Batch:
    """Encounters packed side by side: arrays over all vehicles of the batch."""

    start_ne_m: np.ndarray
    goal_ne_m: np.ndarray
    """(N, 2); an obstacle's goal is its start."""
    mover: np.ndarray
    """(N,) bool: has a goal (DRCA on); False: a hovering non-cooperative obstacle."""
    encounter: np.ndarray
    """(N,) int: encounter index within the batch."""
    sizes: np.ndarray
    """(E,) movers per encounter."""


def _spread(n: int, side_m: float, min_m: float, rng: np.random.Generator,
            avoid: np.ndarray | None = None) -> np.ndarray:
    pts = np.empty((n, 2))
    others = np.empty((0, 2)) if avoid is None else avoid
    for k in range(n):
        while True:
            cand = rng.uniform(-side_m / 2, side_m / 2, 2)
            taken = np.vstack([pts[:k], others])
            if np.linalg.norm(taken - cand, axis=1).min(initial=np.inf) >= min_m:
                pts[k] = cand
                break
    return pts


def encounter(rng: np.random.Generator, d_sep_m: float, max_n: int = 30
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(starts, goals, obstacles) of one random encounter, [m; NE], centred on the origin."""
    n = int(rng.integers(2, max_n + 1))
    side = 4.0 * math.sqrt(n)
    starts = _spread(n, side, 2 * d_sep_m, rng)
    goals = np.empty_like(starts)
    for i in range(n):
        while True:
            cand = rng.uniform(-side / 2, side / 2, 2)
            far = np.linalg.norm(goals[:i] - cand, axis=1).min(initial=np.inf) >= 2 * d_sep_m
            if far and np.linalg.norm(cand - starts[i]) >= side / 3:
                goals[i] = cand
                break
    n_obst = int(rng.integers(1, 4)) if rng.random() < 0.5 else 0
    obst = _spread(n_obst, side, 2 * d_sep_m, rng, np.vstack([starts, goals]))
    return starts, goals, obst


def make_batch(rng: np.random.Generator, count: int, d_sep_m: float, max_n: int = 30) -> Batch:
    """``count`` encounters on a grid, ENCOUNTER_SPACING_M apart."""
    cols = math.ceil(math.sqrt(count))
    parts = []
    for e in range(count):
        starts, goals, obst = encounter(rng, d_sep_m, max_n)
        offset = ENCOUNTER_SPACING_M * np.array([e // cols, e % cols], dtype=float)
        n, m = len(starts), len(obst)
        parts.append((np.vstack([starts, obst]) + offset, np.vstack([goals, obst]) + offset,
                      np.r_[np.ones(n, bool), np.zeros(m, bool)], np.full(n + m, e), n))
    return Batch(np.vstack([p[0] for p in parts]), np.vstack([p[1] for p in parts]),
                 np.concatenate([p[2] for p in parts]), np.concatenate([p[3] for p in parts]),
                 np.array([p[4] for p in parts]))


def fly_batch(batch: Batch, params: DrcaParams, path: str = "velocity",
              quad: QuadParams | None = None) -> list[dict[str, Any]]:
    """Fly one batch; one result dict per encounter (see the module doc).

    An encounter leaves the batch (its vehicles are dropped from the arrays) when all its movers
    arrived or at 6 T_max of its own, so a straggler does not hold up the others.
    """
    quad = quad or QuadParams()
    n_all, n_enc = len(batch.mover), len(batch.sizes)
    t_line = np.where(batch.mover, np.linalg.norm(batch.goal_ne_m - batch.start_ne_m, axis=1)
                      / SPEED_M_S, 0.0)
    t_end_enc = np.zeros(n_enc)
    np.maximum.at(t_end_enc, batch.encounter, 6.0 * t_line)
    arrived_s = np.full(n_all, np.nan)
    infeasible = np.zeros(n_all, bool)
    speed_end = np.zeros(n_all)
    collided = np.zeros(n_enc, bool)
    min_sep = np.full(n_enc, np.inf)
    live = np.arange(n_all)                       # batch indices of the vehicles still flying
    pos = np.c_[batch.start_ne_m, np.full(n_all, -ALT_M)]
    state = set_armed(dataclasses.replace(QuadState.at_rest(pos), on_ground=np.zeros(n_all, bool)),
                      np.ones(n_all, bool))
    tick = params.tick_s
    k = 0
    while live.size:
        t_s = k * tick
        enc, goal, mover = batch.encounter[live], batch.goal_ne_m[live], batch.mover[live]
        p_ne = state.pos_ned_m[:, :2]
        to_goal = goal - p_ne
        dist = np.linalg.norm(to_goal, axis=1)
        newly = mover & np.isnan(arrived_s[live]) & (dist <= ARRIVE_RADIUS_M)
        arrived_s[live[newly]] = t_s
        waiting = np.zeros(n_enc, bool)
        waiting[enc[mover & np.isnan(arrived_s[live])]] = True
        stay = waiting[enc] & (t_s <= t_end_enc[enc])
        if not stay.all():
            speed_end[live[~stay]] = np.linalg.norm(state.vel_ned_m_s[~stay, :2], axis=1)
            live = live[stay]
            state = _subset(state, stay)
            if not live.size:
                break
            enc, goal, mover, p_ne = enc[stay], goal[stay], mover[stay], p_ne[stay]
            to_goal, dist = to_goal[stay], dist[stay]
        i_idx, j_idx = pairs_within(p_ne, 2.0 * params.d_sep_m)
        if i_idx.size:
            sep = np.linalg.norm(p_ne[i_idx] - p_ne[j_idx], axis=1)
            collided[enc[i_idx[sep < params.d_sep_m]]] = True
            np.minimum.at(min_sep, enc[i_idx], sep)
        v_d = np.zeros((live.size, 3))
        scale = SPEED_M_S * np.minimum(1.0, dist / SLOW_RADIUS_M) / np.maximum(dist, 1e-9)
        v_d[:, :2] = to_goal * scale[:, None]
        v_d[:, 2] = 0.5 * (-ALT_M - state.pos_ned_m[:, 2])
        out = run_path(path, state.pos_ned_m, state.vel_ned_m_s, v_d, params, active=mover)
        if out.drca.infeasible is not None:
            infeasible[live] |= out.drca.infeasible
        command = Command(np.nan_to_num(out.setpoint_vel_ned_m_s, nan=0.0),
                          out.setpoint_acc_ned_m_s2)
        for _ in range(4):
            state = step_quad(state, command, tick / 4, quad)
        k += 1
    late = batch.mover & ~(arrived_s <= 6.0 * t_line)
    rows = []
    for e in range(n_enc):
        mine = batch.encounter == e
        lost = late & mine
        done = mine & batch.mover & ~late
        rows.append({
            "vehicles": int(batch.sizes[e]), "obstacles": int((mine & ~batch.mover).sum()),
            "collision": bool(collided[e]),
            "min_sep_m": float(min_sep[e]) if np.isfinite(min_sep[e]) else None,
            "not_arrived": int(lost.sum()),
            "infeasible": int((lost & infeasible).sum()),
            "deadlock": int((lost & ~infeasible & (speed_end < STUCK_SPEED_M_S)).sum()),
            "time_ratio": float(np.mean(arrived_s[done] / t_line[done])) if done.any() else None,
        })
    return rows


def _subset(state: QuadState, keep: np.ndarray) -> QuadState:
    return QuadState(state.pos_ned_m[keep], state.vel_ned_m_s[keep], state.acc_ned_m_s2[keep],
                     state.armed[keep], state.on_ground[keep])


def run_campaign(seed: int, encounters: int, batch_size: int, params: DrcaParams, *,
                 path: str = "velocity", max_n: int = 30, first_batch: int = 0,
                 progress: Callable[[int, list[dict[str, Any]]], None] | None = None
                 ) -> list[dict[str, Any]]:
    """``encounters`` encounters in batches of ``batch_size``; every result row.

    Batch b draws from its own generator (seed, b), so batches can be flown in any order, in
    parallel, or resumed at ``first_batch``.
    """
    rows: list[dict[str, Any]] = []
    done, b = 0, first_batch
    while done < encounters:
        count = min(batch_size, encounters - done)
        batch = make_batch(np.random.default_rng([seed, b]), count, params.d_sep_m, max_n)
        got = fly_batch(batch, params, path)
        rows += got
        done += count
        b += 1
        if progress is not None:
            progress(done, got)
    return rows


def summarize(rows: list[dict[str, Any]]) -> dict[str, float]:
    """Counts and rates over a campaign's rows."""
    movers = sum(int(r["vehicles"]) for r in rows)
    lost = sum(int(r["not_arrived"]) for r in rows)
    seps = [float(r["min_sep_m"]) for r in rows if r["min_sep_m"] is not None]
    return {
        "encounters": len(rows), "vehicles": movers,
        "with_obstacles": sum(1 for r in rows if int(r["obstacles"]) > 0),
        "collisions": sum(1 for r in rows if r["collision"]),
        "min_sep_m": min(seps) if seps else float("nan"),
        "not_arrived": lost,
        "deadlocks": sum(int(r["deadlock"]) for r in rows),
        "infeasible": sum(int(r["infeasible"]) for r in rows),
        "still_moving": lost - sum(int(r["deadlock"]) + int(r["infeasible"]) for r in rows),
        "encounters_with_deadlock": sum(1 for r in rows if int(r["not_arrived"]) > 0),
        "vehicle_not_arrived_rate": lost / movers if movers else float("nan"),
    }
