"""Distributed Reactive Collision Avoidance (Lalish & Morgansen), as flown by Melander (2010).

One call computes every vehicle's control from one frozen snapshot of all states (simultaneous
update), vectorized over vehicles and over the in-bound pairs. The algorithm is planar and works
on (north, east) [m; NED]. docs/drca.md maps each step to the thesis's equations; DESIGN.md
section 3 is the specification.

Arrays: rows are vehicles; ``(N, 2)`` arrays are (north, east).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gcs.core import barrier
from gcs.core.neighbors import pairs_within
from gcs.core.params import DrcaParams

#: One tolerance for degenerate geometry (zero-length vectors) [m or m/s].
EPS = 1e-9

MODE_FREE, MODE_MAINTAIN, MODE_MANEUVER = 0, 1, 2
MODE_NAMES = ("free", "maintain", "maneuver")

#: Rotation by +90 degrees counter-clockwise seen from above, in (north, east): north -> west.
LEFT_NE = np.array([[0.0, 1.0], [-1.0, 0.0]])


@dataclass(frozen=True, slots=True)
class DrcaResult:
    """Output of :func:`step` for N vehicles."""

    u_ne_m_s2: np.ndarray
    """(N, 2) control acceleration after saturation S [m/s^2; NE]."""
    mode: np.ndarray
    """(N,) int8: MODE_FREE, MODE_MAINTAIN or MODE_MANEUVER."""
    in_bound: np.ndarray
    """(N,) bool: some other vehicle closer than gamma."""
    conflict: np.ndarray
    """(N,) bool: some in-bound vehicle in conflict (or colliding and closing)."""
    collision: np.ndarray
    """(N,) bool: some vehicle closer than its pair d_sep."""
    p_plus: np.ndarray
    """(N, 2) p+ per axis (t, n), in (0, eps] [m/s]."""
    p_minus: np.ndarray
    """(N, 2) p- per axis (t, n), in (0, eps] [m/s]."""
    u_d_box_ne_m_s2: np.ndarray
    """(N, 2) desired control clipped to the u_d box [m/s^2; NE]."""
    nearest_m: np.ndarray
    """(N,) distance to the nearest present vehicle within gamma, inf if none [m]."""
    n_pairs: int
    """Number of directed in-bound pairs evaluated."""
    infeasible: np.ndarray | None = None
    """(N,) bool, barrier maneuver only: no control met every constraint, the vehicle braked."""


def turn_matrix(turn: str) -> np.ndarray:
    """(2, 2) rotation by 90 degrees to the given side, in (north, east)."""
    return LEFT_NE if turn == "left" else -LEFT_NE


def turn_accel_ne(heading_ne: np.ndarray, params: DrcaParams) -> np.ndarray:
    """Maneuver acceleration u_max L h for unit headings h, (N, 2) [m/s^2; NE]."""
    return np.asarray(params.u_max_m_s2 * heading_ne @ turn_matrix(params.turn).T)


def _unit(vec: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    norm = np.linalg.norm(vec, axis=-1)
    with np.errstate(all="ignore"):
        unit = np.where(norm[..., None] > EPS, vec / norm[..., None], 0.0)
    return unit, norm


def axes(vel_ne_m_s: np.ndarray, params: DrcaParams) -> tuple[np.ndarray, np.ndarray]:
    """Unit axes t, n per vehicle, each (N, 2).

    World decomposition: t = north, n = east (quadrotors, the thesis). Body: t = v/|v|,
    n = L t; a vehicle slower than hover_speed has no heading and falls back to world axes.
    """
    n_veh = vel_ne_m_s.shape[0]
    t_ax = np.tile([1.0, 0.0], (n_veh, 1))
    n_ax = np.tile([0.0, 1.0], (n_veh, 1))
    if params.decomposition == "body":
        unit, speed = _unit(vel_ne_m_s)
        moving = speed >= params.hover_speed_m_s
        t_ax[moving] = unit[moving]
        n_ax[moving] = unit[moving] @ turn_matrix("left").T
    return t_ax, n_ax


def control_function(p_plus: np.ndarray, p_minus: np.ndarray, u_d: np.ndarray,
                     u_max: float, eps: float) -> np.ndarray:
    """Bilinear F(p+, p-) of thesis eq. 2.18, elementwise; u_min = -u_max.

    F(eps, eps) = u_d, F(0, 0) = 0, F(eps, 0) = u_min, F(0, eps) = u_max.
    """
    u_min = -u_max
    # (u_max + u_min) first: u_d - u_max - u_min would round a tiny u_d away.
    return np.asarray((u_min / eps) * p_plus + (u_max / eps) * p_minus
                      + ((u_d - (u_max + u_min)) / eps**2) * p_plus * p_minus)


def saturate(u_tn: np.ndarray, v_tn: np.ndarray, u_max: float, s_max: float) -> np.ndarray:
    """Sign-preserving saturation S onto C, in the (t, n) components, shapes (N, 2).

    C: |u| <= u_max, and u.v <= 0 when |v| >= s_max. Components that add speed are scaled toward
    zero (never past it) until u.v = 0; then the whole vector is scaled into the disc. Every
    output component has the sign of its input or is zero (thesis eq. 2.26-2.27 rest on this).
    """
    u = u_tn.copy()
    speed = np.linalg.norm(v_tn, axis=1)
    prod = u * v_tn
    adding = np.where(prod > 0, prod, 0.0).sum(axis=1)
    removing = np.where(prod < 0, prod, 0.0).sum(axis=1)
    fast = (speed >= s_max) & (adding + removing > 0)
    with np.errstate(all="ignore"):
        scale = np.where(fast, -removing / np.where(adding > 0, adding, 1.0), 1.0)
    u = np.where(prod > 0, u * scale[:, None], u)
    norm = np.linalg.norm(u, axis=1)
    with np.errstate(all="ignore"):
        shrink = np.where(norm > u_max, u_max / np.where(norm > 0, norm, 1.0), 1.0)
    limited: np.ndarray = u * shrink[:, None]
    return limited


def _min_per_vehicle(n_veh: int, idx: np.ndarray, values: np.ndarray,
                     fill: float) -> np.ndarray:
    out = np.full(n_veh, fill)
    np.minimum.at(out, idx, values)
    return out


def step(pos_ne_m: np.ndarray, vel_ne_m_s: np.ndarray, u_d_ne_m_s2: np.ndarray,
         params: DrcaParams, *, active: np.ndarray | None = None,
         present: np.ndarray | None = None, d_sep_m: np.ndarray | None = None,
         vel_des_ne_m_s: np.ndarray | None = None, gain_s: float | None = None,
         priority: np.ndarray | None = None) -> DrcaResult:
    """DRCA control for every vehicle against every other, from one snapshot.

    pos_ne_m, vel_ne_m_s: (N, 2) [m], [m/s; NE]. u_d_ne_m_s2: (N, 2) desired control [m/s^2; NE].
    active: (N,) bool, vehicles that run DRCA (the others pass u_d through but remain obstacles).
    present: (N,) bool, vehicles that take part at all (e.g. airborne); absent ones are no
    obstacle and get u_d. d_sep_m: (N,) per-vehicle separation; a pair uses the mean of its two
    (default: params.d_sep_m for all). vel_des_ne_m_s: (N, 2) desired velocity v_d and gain_s
    the command path's u_d = (v_d - v)/gain_s, used by the barrier maneuver's liveness bias only
    (default: the velocity and params.vel_tau_s). priority: (N,), the barrier's deadlock-breaking
    order (default the row index; see barrier.filter_accel). Inputs are not modified.
    """
    pos = np.asarray(pos_ne_m, dtype=float)
    vel = np.asarray(vel_ne_m_s, dtype=float)
    u_d = np.asarray(u_d_ne_m_s2, dtype=float)
    n_veh = _check_inputs(pos, vel, u_d)
    active = np.ones(n_veh, bool) if active is None else np.asarray(active, bool)
    present = np.ones(n_veh, bool) if present is None else np.asarray(present, bool)
    d_veh = np.full(n_veh, params.d_sep_m) if d_sep_m is None else np.asarray(d_sep_m, float)
    eps, u_max = params.eps_m_s, params.u_max_m_s2

    t_ax, n_ax = axes(vel, params)
    u_d_tn = np.clip(np.stack([(u_d * t_ax).sum(1), (u_d * n_ax).sum(1)], axis=1), -u_max, u_max)
    v_tn = np.stack([(vel * t_ax).sum(1), (vel * n_ax).sum(1)], axis=1)

    i_idx, j_idx = pairs_within(pos, params.gamma_m, present)
    if params.maneuver == "barrier":
        intent = vel if vel_des_ne_m_s is None else np.asarray(vel_des_ne_m_s, float)
        return _barrier_step(pos, vel, u_d_tn[:, :1] * t_ax + u_d_tn[:, 1:] * n_ax, intent,
                             d_veh, params, params.vel_tau_s if gain_s is None else gain_s,
                             i_idx, j_idx, active & present, priority)
    pair = _pair_geometry(pos, vel, d_veh, i_idx, j_idx)
    in_bound = np.bincount(i_idx, minlength=n_veh) > 0
    collision = np.bincount(i_idx, weights=pair["collision"], minlength=n_veh) > 0
    conflict = np.bincount(i_idx, weights=pair["maneuver"], minlength=n_veh) > 0
    nearest_m = _min_per_vehicle(n_veh, i_idx, pair["dist"], np.inf)

    p_plus, p_minus = _p_extremes(pair, t_ax, n_ax, i_idx, n_veh, eps)
    u_maintain = control_function(p_plus, p_minus, u_d_tn, u_max, eps)
    u_maneuver = _maneuver_tn(vel, pair, i_idx, n_veh, conflict, params, t_ax, n_ax)

    mode = np.where(conflict, MODE_MANEUVER, np.where(in_bound, MODE_MAINTAIN, MODE_FREE))
    mode = np.where(active & present, mode, MODE_FREE).astype(np.int8)
    u_tn = np.select([mode[:, None] == MODE_MANEUVER, mode[:, None] == MODE_MAINTAIN],
                     [u_maneuver, u_maintain], u_d_tn)
    u_tn = saturate(u_tn, v_tn, u_max, params.s_max_m_s)
    u_ne = u_tn[:, :1] * t_ax + u_tn[:, 1:] * n_ax
    u_d_box = u_d_tn[:, :1] * t_ax + u_d_tn[:, 1:] * n_ax
    return DrcaResult(u_ne_m_s2=u_ne, mode=mode, in_bound=in_bound, conflict=conflict & ~collision,
                      collision=collision, p_plus=p_plus, p_minus=p_minus,
                      u_d_box_ne_m_s2=u_d_box, nearest_m=nearest_m, n_pairs=len(i_idx))


def _barrier_step(pos: np.ndarray, vel: np.ndarray, u_d_box: np.ndarray, intent: np.ndarray,
                  d_veh: np.ndarray, params: DrcaParams, gain_s: float, i_idx: np.ndarray,
                  j_idx: np.ndarray, running: np.ndarray,
                  priority: np.ndarray | None) -> DrcaResult:
    """The barrier maneuver (gcs/core/barrier.py): mode maneuver where the filter acted.

    The flags are DRCA's (in bound, conflict, collision), from the cone test without angles.
    """
    n_veh = len(pos)
    rx, ry = pos[j_idx, 0] - pos[i_idx, 0], pos[j_idx, 1] - pos[i_idx, 1]
    vx, vy = vel[i_idx, 0] - vel[j_idx, 0], vel[i_idx, 1] - vel[j_idx, 1]
    d_pair = 0.5 * (d_veh[i_idx] + d_veh[j_idx])
    dist = np.sqrt(rx * rx + ry * ry)
    hit = barrier.in_cone(rx, ry, vx, vy, d_pair)
    in_bound = np.bincount(i_idx, minlength=n_veh) > 0
    collision = np.bincount(i_idx[dist < d_pair], minlength=n_veh) > 0
    conflict = np.bincount(i_idx[hit], minlength=n_veh) > 0
    nearest_m = _min_per_vehicle(n_veh, i_idx, dist, np.inf)
    turning = barrier.intent_conflict(pos, vel, intent, d_veh, i_idx, j_idx,
                                      params.hover_speed_m_s, running,
                                      params.barrier_bias_horizon_s)
    res = barrier.filter_accel(pos, vel, u_d_box, intent, i_idx, j_idx, running, turning,
                               params, gain_s, d_veh, priority)
    mode = np.where(res.active, MODE_MANEUVER, np.where(in_bound, MODE_MAINTAIN, MODE_FREE))
    mode = np.where(running, mode, MODE_FREE).astype(np.int8)
    full = np.full((n_veh, 2), params.eps_m_s)
    return DrcaResult(u_ne_m_s2=res.u_ne_m_s2, mode=mode, in_bound=in_bound,
                      conflict=conflict & ~collision, collision=collision, p_plus=full,
                      p_minus=full.copy(), u_d_box_ne_m_s2=u_d_box, nearest_m=nearest_m,
                      n_pairs=len(i_idx), infeasible=res.infeasible)


def _check_inputs(pos: np.ndarray, vel: np.ndarray, u_d: np.ndarray) -> int:
    if pos.ndim != 2 or pos.shape[1] != 2:
        raise ValueError(f"pos_ne_m must have shape (N, 2), got {pos.shape}")
    for name, arr in (("vel_ne_m_s", vel), ("u_d_ne_m_s2", u_d)):
        if arr.shape != pos.shape:
            raise ValueError(f"{name} must have shape {pos.shape}, got {arr.shape}")
    for name, arr in (("pos_ne_m", pos), ("vel_ne_m_s", vel), ("u_d_ne_m_s2", u_d)):
        if not np.all(np.isfinite(arr)):
            raise ValueError(f"{name} must be finite")
    return int(pos.shape[0])


def _pair_geometry(pos: np.ndarray, vel: np.ndarray, d_veh: np.ndarray,
                   i_idx: np.ndarray, j_idx: np.ndarray) -> dict[str, np.ndarray]:
    """Collision cone quantities per directed pair (i, j), each (M,) or (M, 2).

    Written per component (rx, ry, ...) rather than with axis sums: this is the hot path.
    """
    rel_r = pos[j_idx] - pos[i_idx]          # r = r_j - r_i
    rel_v = vel[i_idx] - vel[j_idx]          # v = v_i - v_j (opposite sense)
    rx, ry, vx, vy = rel_r[:, 0], rel_r[:, 1], rel_v[:, 0], rel_v[:, 1]
    d_pair = 0.5 * (d_veh[i_idx] + d_veh[j_idx])
    dist = np.sqrt(rx * rx + ry * ry)
    v_norm = np.sqrt(vx * vx + vy * vy)
    beta = np.arctan2(rx * vy - ry * vx, rx * vx + ry * vy)     # signed angle r -> v
    # Coincident vehicles have no bearing (atan2 of signed zeros would pick 0 or pi at random):
    # call them head-on, so a moving pair maneuvers apart.
    beta = np.where(dist > EPS, beta, 0.0)
    with np.errstate(all="ignore"):
        inv_dist = np.where(dist > EPS, 1.0 / dist, 0.0)
        sin_a = np.minimum(d_pair * np.where(dist > EPS, inv_dist, np.inf), 1.0)
    collision = dist < d_pair
    # |beta| < alpha without angles (barrier.in_cone), the same float operations as the
    # compiled kernel's, so the two agree at the cone's very edge too (atan2/asin of numpy's
    # SIMD loops and of libm differ by an ulp there). A colliding pair has alpha = pi/2: closing
    # counts as conflict, so the maneuver runs; coincident vehicles are head-on (beta = 0).
    inside = barrier.in_cone(rx, ry, vx, vy, d_pair)
    maneuver = (v_norm > EPS) & np.where(dist > EPS, inside, True)
    sin_s = np.where(beta >= 0, sin_a, -sin_a)                  # sgn(0) = +1
    cos_a = np.sqrt(1.0 - sin_a * sin_a)
    ux, uy = rx * inv_dist, ry * inv_dist
    cx, cy = cos_a * ux - sin_s * uy, sin_s * ux + cos_a * uy    # c = R(sgn(beta) alpha) r/|r|
    c_dot_v = cx * vx + cy * vy
    k = np.where(c_dot_v > 0, c_dot_v, 0.0)
    e_vec = np.stack([vx - k * cx, vy - k * cy], axis=1)
    # Where e = 0 (v at the apex or on an edge), the inward direction into the cone there:
    # the axis of the cone at the apex, the edge's inward normal on an edge.
    at_apex = v_norm <= EPS
    inward = np.where(at_apex[:, None], np.stack([ux, uy], axis=1),
                      np.stack([ux - (ux * cx + uy * cy) * cx, uy - (ux * cx + uy * cy) * cy], 1))
    return {"dist": dist, "v": rel_v, "e": e_vec, "collision": collision, "maneuver": maneuver,
            "at_apex": at_apex, "inward": inward, "cos_alpha": cos_a}


def _p_extremes(pair: dict[str, np.ndarray], t_ax: np.ndarray, n_ax: np.ndarray,
                i_idx: np.ndarray, n_veh: int, eps: float) -> tuple[np.ndarray, np.ndarray]:
    """p+ and p- per vehicle and axis (thesis eq. 2.15-2.17), each (N, 2), in [0, eps].

    p = |e|^2/(e.ax) is the distance along the axis to the plane through the nearest cone
    point, normal to e. Where e = 0 (v at the cone's apex, i.e. the pair at rest relative to each
    other, or exactly on an edge) that plane does not exist; the exact distance along an axis is
    then 0 in a direction that enters the cone and infinite in one that does not (the cone is
    convex): a pair at rest blocks only the half-axes pointing into its cone (docs/drca.md).
    """
    e_vec = pair["e"]
    ex, ey = e_vec[:, 0], e_vec[:, 1]
    e_sq = ex * ex + ey * ey
    degenerate = e_sq <= EPS * EPS
    p_plus = np.full((n_veh, 2), eps)
    p_minus = np.full((n_veh, 2), eps)
    for k, ax in enumerate((t_ax, n_ax)):
        axi = ax[i_idx]
        denom = ex * axi[:, 0] + ey * axi[:, 1]
        with np.errstate(all="ignore"):
            p = np.where(denom != 0, e_sq / np.where(denom != 0, denom, 1.0), np.inf)
        pos_part = np.where(p > 0, p, np.inf)
        neg_part = np.where(p < 0, -p, np.inf)
        if degenerate.any():
            along = pair["inward"][:, 0] * axi[:, 0] + pair["inward"][:, 1] * axi[:, 1]
            limit = np.where(pair["at_apex"], pair["cos_alpha"], 0.0)
            # +ax enters the cone: no room to increase v_ax (p-); -ax enters: p+.
            pos_part = np.where(degenerate, np.where(-along > limit, 0.0, np.inf), pos_part)
            neg_part = np.where(degenerate, np.where(along > limit, 0.0, np.inf), neg_part)
        np.minimum.at(p_plus[:, k], i_idx, pos_part)
        np.minimum.at(p_minus[:, k], i_idx, neg_part)
    return p_plus, p_minus


def _maneuver_tn(vel: np.ndarray, pair: dict[str, np.ndarray], i_idx: np.ndarray, n_veh: int,
                 conflict: np.ndarray, params: DrcaParams,
                 t_ax: np.ndarray, n_ax: np.ndarray) -> np.ndarray:
    """Deconfliction maneuver u = u_max L v_i/|v_i| in (t, n) components, (N, 2).

    Hovering rule: a vehicle slower than hover_speed has no heading, so it turns the relative
    velocity of its nearest conflict instead: u = u_max L (v_i - v_j)/|v_i - v_j|. In a head-on
    encounter that is the same side as its own velocity would give, and it makes a hovering
    vehicle step aside (thesis scenario 2).
    """
    heading, speed = _unit(vel)
    hovering = speed < params.hover_speed_m_s
    need = np.flatnonzero(pair["maneuver"] & hovering[i_idx] & conflict[i_idx])
    if need.size:
        order = need[np.argsort(-pair["dist"][need], kind="stable")]
        nearest = np.full(n_veh, -1)
        nearest[i_idx[order]] = order       # last write wins: the smallest distance
        chosen = nearest[nearest >= 0]
        rel_hat, _ = _unit(pair["v"][chosen])
        heading[i_idx[chosen]] = rel_hat
    u_ne = turn_accel_ne(heading, params)
    return np.stack([(u_ne * t_ax).sum(1), (u_ne * n_ax).sum(1)], axis=1)
