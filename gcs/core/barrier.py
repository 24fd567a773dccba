"""Safety-barrier maneuver: a decentralized filter on every vehicle's acceleration, per tick.

The certificate (docs/drca.md, "The barrier maneuver"): each vehicle i carries its *look-ahead
segment* S_i = [p_i, p_i + T v_i], T = s_max/a_brake + lag. Invariant: every pair's segments are
at least D = d_sep + margin apart. From one snapshot, every unordered pair (i, j) computes the
closest points c_i in S_i, c_j in S_j once (so both sides use the same plane); vehicle i keeps its
next segment on its side of the plane through their midpoint, D/2 from it (D from c_j when j does
not cooperate). That is one half-plane n.u >= beta per pair on i's acceleration u, because both
ends of the next segment are affine in u on the double integrator. Braking (decelerate by a_brake
along -v, or stop within the tick) keeps S_i' inside S_i, so it satisfies every constraint: the
filter is always feasible while the invariant holds. A speed half-plane keeps |v'| <= s_max and an
inscribed octagon keeps |u| <= u_max.

The filter: u = argmin |u - u_nom|^2 over those half-planes, solved exactly in 2-D for every
vehicle whose nominal breaks one (candidates: u_nom, its projection on each line, every corner;
the nearest feasible one), vectorized over vehicles and constraints. No feasible candidate (only
when the invariant was already broken, e.g. by a real vehicle's lag): brake, and say so.

Liveness: the nominal steers a vehicle in conflict (DRCA's cone test) toward its desired
velocity turned by barrier_turn_deg to the ``turn`` side: symmetric traffic forms a roundabout
instead of a wall. Vehicles that do not want to move get no bias, so hovering ones stay put.
Arrays: rows are vehicles, (N, 2) arrays are (north, east).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gcs.core.params import DrcaParams

EPS = 1e-9
#: Squared lengths below this are points (segment geometry) [m^2].
EPS_SQ = 1e-20
#: Feasibility tolerance of a candidate against a half-plane [m/s^2].
TOL_M_S2 = 1e-7
#: Where a pair's segments are closer than d_sep + RESTORE_BELOW_M, the filter asks for
#: RESTORE_M more per tick (back toward D) [m].
RESTORE_M = 0.004
RESTORE_BELOW_M = 0.1
#: A vehicle slower than this share of its desired speed may be blocked (deadlock breaking).
BLOCKED_SPEED_SHARE = 0.25
#: Neighbours whose segments are within this of D count for deadlock breaking [m].
YIELD_RANGE_M = 0.3
_OCT = np.stack([np.cos(np.arange(8) * np.pi / 4), np.sin(np.arange(8) * np.pi / 4)], axis=1)


@dataclass(frozen=True, slots=True)
class BarrierResult:
    """Output of :func:`filter_accel` for N vehicles."""

    u_ne_m_s2: np.ndarray
    """(N, 2) filtered acceleration [m/s^2; NE]."""
    active: np.ndarray
    """(N,) bool: the filter changed the nominal (some constraint was binding)."""
    infeasible: np.ndarray
    """(N,) bool: no control satisfied every constraint; the vehicle brakes."""
    u_nom_ne_m_s2: np.ndarray
    """(N, 2) nominal (u_d plus the liveness bias, in the disc) [m/s^2; NE]."""


def horizon_s(params: DrcaParams) -> float:
    """Look-ahead T = s_max/a_brake + lag [s]."""
    return params.s_max_m_s / params.brake_m_s2 + params.barrier_lag_s


def separation_m(params: DrcaParams) -> float:
    """D: the segment separation the filter keeps, d_sep + barrier_margin_m [m]."""
    return params.d_sep_m + params.barrier_margin_m


def approach_share(params: DrcaParams) -> float:
    """Share of a pair's gap excess over D that one tick may use up: tick/barrier_approach_s,
    at most 1 (1: all of it, the certificate's one-tick barrier)."""
    if params.barrier_approach_s <= params.tick_s:
        return 1.0
    return params.tick_s / params.barrier_approach_s


def approach_band_m(params: DrcaParams) -> float:
    """Excess over D within which the approach rate applies: 2 s_max barrier_approach_s [m], the
    distance a head-on pair at s_max closes in one approach time constant; farther apart a pair
    closes freely down to the band's edge (so that only neighbours within it constrain)."""
    return 2.0 * params.s_max_m_s * params.barrier_approach_s


def segment_closest(p1: np.ndarray, d1: np.ndarray, p2: np.ndarray,
                    d2: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Closest points of segments p1 + s d1 and p2 + t d2 (s, t in [0, 1]), each (M, 2).

    Ericson, Real-Time Collision Detection 5.1.9, vectorized. Deterministic for a given order of
    the two segments (callers evaluate each unordered pair once).
    """
    r = p1 - p2
    a = (d1 * d1).sum(1)
    e = (d2 * d2).sum(1)
    f = (d2 * r).sum(1)
    c = (d1 * r).sum(1)
    b = (d1 * d2).sum(1)
    a_ok, e_ok = a > EPS_SQ, e > EPS_SQ
    safe_a = np.where(a_ok, a, 1.0)
    safe_e = np.where(e_ok, e, 1.0)
    denom = a * e - b * b
    with np.errstate(all="ignore"):
        s = np.where(denom > EPS_SQ * (a + e), np.clip((b * f - c * e) / np.where(
            denom > 0, denom, 1.0), 0.0, 1.0), 0.0)
        t = (b * s + f) / safe_e
        s = np.where(t < 0, np.clip(-c / safe_a, 0.0, 1.0),
                     np.where(t > 1, np.clip((b - c) / safe_a, 0.0, 1.0), s))
        t = np.clip(t, 0.0, 1.0)
    # One or both segments are points.
    s = np.where(~a_ok, 0.0, np.where(~e_ok, np.clip(-c / safe_a, 0.0, 1.0), s))
    t = np.where(~e_ok, 0.0, np.where(~a_ok, np.clip(f / safe_e, 0.0, 1.0), t))
    return p1 + s[:, None] * d1, p2 + t[:, None] * d2


def segment_gaps_m(pos_ne_m: np.ndarray, vel_ne_m_s: np.ndarray, i_idx: np.ndarray,
                   j_idx: np.ndarray, t_s: float) -> np.ndarray:
    """Distance between the look-ahead segments of pairs (i, j), (M,) [m] (the invariant)."""
    seg = vel_ne_m_s * t_s
    c_i, c_j = segment_closest(pos_ne_m[i_idx], seg[i_idx], pos_ne_m[j_idx], seg[j_idx])
    return np.asarray(np.linalg.norm(c_i - c_j, axis=1))


def intent_conflict(pos: np.ndarray, vel: np.ndarray, intent: np.ndarray, d_veh: np.ndarray,
                    i_idx: np.ndarray, j_idx: np.ndarray, hover_speed_m_s: float,
                    running: np.ndarray, horizon_s: float) -> np.ndarray:
    """(N,) bool: i's desired velocity would bring it within d of an in-bound j that itself
    wants to move (|v_d,j| >= hover_speed) or does not run DRCA (an obstacle, which will not
    make room) within horizon_s: the liveness bias's trigger.

    The cone test of DRCA, on v_d,i - v_j instead of v_i - v_j, so that vehicles jammed at rest
    still see their conflict, truncated at horizon_s (ORCA's truncated velocity obstacle): a
    conflict further off in time leaves v_d alone, because the traffic changes before it comes
    and the filter stops a vehicle in time anyway. Cooperative vehicles that want to stay
    (hovering, arrived) trigger nobody: one enters a slot among hovering vehicles straight.
    """
    n = pos.shape[0]
    speed_sq = (intent * intent).sum(1)
    wants = speed_sq >= hover_speed_m_s**2
    # Only pairs whose i wants to move and whose j wants to move (or is an obstacle) trigger.
    keep = np.flatnonzero(wants[i_idx] & (wants[j_idx] | ~running[j_idx]))
    i_k, j_k = i_idx[keep], j_idx[keep]
    rx, ry = pos[j_k, 0] - pos[i_k, 0], pos[j_k, 1] - pos[i_k, 1]
    wx, wy = intent[i_k, 0] - vel[j_k, 0], intent[i_k, 1] - vel[j_k, 1]
    d_pair = 0.5 * (d_veh[i_k] + d_veh[j_k])
    hit = in_cone(rx, ry, wx, wy, d_pair) & (
        contact_time_s(rx, ry, wx, wy, d_pair) < horizon_s)
    return np.bincount(i_k[hit], minlength=n) > 0


def contact_time_s(rx: np.ndarray, ry: np.ndarray, wx: np.ndarray, wy: np.ndarray,
                   d_pair: np.ndarray) -> np.ndarray:
    """First t >= 0 with |r - w t| = d for pairs inside the cone (in_cone true) [s].

    t = (r.w - sqrt((r.w)^2 - |w|^2 (|r|^2 - d^2)))/|w|^2; 0 for a pair already within d.
    Meaningless (but finite) outside the cone: callers mask with in_cone.
    """
    dot = rx * wx + ry * wy
    w_sq = wx * wx + wy * wy
    disc = np.maximum(dot * dot - w_sq * np.maximum(rx * rx + ry * ry - d_pair * d_pair, 0.0),
                      0.0)
    with np.errstate(all="ignore"):
        t_s = (dot - np.sqrt(disc)) / np.where(w_sq > EPS_SQ, w_sq, 1.0)
    return np.asarray(np.maximum(t_s, 0.0))


def in_cone(rx: np.ndarray, ry: np.ndarray, wx: np.ndarray, wy: np.ndarray,
            d_pair: np.ndarray) -> np.ndarray:
    """DRCA's conflict test |angle(r, w)| < alpha = asin(min(1, d/|r|)) without angles.

    <=> r.w > 0 and (r.w)^2 > |w|^2 (|r|^2 - d^2) (inside d, alpha = pi/2: r.w > 0).
    """
    dot = rx * wx + ry * wy
    return np.asarray((dot > 0) & (dot * dot > (wx * wx + wy * wy) * np.maximum(
        rx * rx + ry * ry - d_pair * d_pair, 0.0)))


def brake_accel(vel_ne_m_s: np.ndarray, brake_m_s2: float, tick_s: float) -> np.ndarray:
    """Braking control: -a_brake v/|v|, or exactly stop within the tick if slower, (N, 2)."""
    speed = np.linalg.norm(vel_ne_m_s, axis=1, keepdims=True)
    with np.errstate(all="ignore"):
        full = -brake_m_s2 * vel_ne_m_s / np.where(speed > EPS, speed, 1.0)
    brake: np.ndarray = np.where(speed > brake_m_s2 * tick_s, full, -vel_ne_m_s / tick_s)
    return brake


def filter_accel(pos_ne_m: np.ndarray, vel_ne_m_s: np.ndarray, u_d_ne_m_s2: np.ndarray,
                 intent_ne_m_s: np.ndarray, i_idx: np.ndarray, j_idx: np.ndarray,
                 active: np.ndarray, turning: np.ndarray, params: DrcaParams,
                 gain_s: float, d_sep_m: np.ndarray,
                 priority: np.ndarray | None = None) -> BarrierResult:
    """Filtered acceleration of every vehicle (inactive ones get u_d).

    i_idx, j_idx: directed in-bound pairs (every unordered pair in both directions, as
    neighbors.pairs_within returns them). intent_ne_m_s: (N, 2) desired velocity v_d, used only
    by the liveness bias and deadlock breaking. d_sep_m: (N,) per-vehicle separation (a stale
    vehicle's is grown); a pair keeps D = the mean of its two + margin.
    priority: (N,) deadlock breaking's order, higher goes first (default: the row index; shards
    pass one that every shard computes alike: gcs.core.remote_fleet.Obstacles.priority).
    """
    n = pos_ne_m.shape[0]
    u_a, tick = params.u_max_m_s2, params.tick_s
    t_look = horizon_s(params)
    d_keep = separation_m(params)
    d_veh = np.asarray(d_sep_m, float)
    rank = np.arange(n) if priority is None else np.asarray(priority)
    # Constraints of every directed pair whose i runs the filter.
    nrm, beta, own, other, gap = _pair_constraints(
        pos_ne_m, vel_ne_m_s, i_idx, j_idx, active, tick, t_look, d_keep,
        prune_margin_m(vel_ne_m_s, params), params.barrier_margin_m, d_veh,
        approach_share(params), approach_band_m(params))
    d_dir = 0.5 * (d_veh[own] + d_veh[other]) + params.barrier_margin_m
    blocked = _blocked(pos_ne_m, vel_ne_m_s, intent_ne_m_s, own, other, gap, active, params,
                       d_dir)
    # A blocked vehicle turns too (dead ahead of a non-cooperative obstacle, nothing else would
    # ever move it sideways).
    u_nom = _nominal(u_d_ne_m_s2, intent_ne_m_s, turning | blocked, active, params, gain_s)
    u_nom = _yield(u_nom, pos_ne_m, intent_ne_m_s, nrm, own, other, gap, active, blocked,
                   params, d_dir, rank)
    s_nrm, s_beta = _speed_constraint(vel_ne_m_s, params)
    slack = (nrm * u_nom[own]).sum(1) - beta
    bad = np.zeros(n, bool)
    bad[own[slack < -TOL_M_S2]] = True
    bad |= (s_nrm * u_nom).sum(1) - s_beta < -TOL_M_S2
    bad &= active
    u = u_nom.copy()
    infeasible = np.zeros(n, bool)
    if bad.any():
        rows = np.flatnonzero(bad)
        keep = bad[own] & (beta > -u_a)   # a half-plane with beta <= -u_a never binds in the disc
        u_rows, ok = _solve(rows, u_nom, own[keep], nrm[keep], beta[keep], s_nrm, s_beta, u_a)
        brake = brake_accel(vel_ne_m_s[rows], params.brake_m_s2, tick)
        u[rows] = np.where(ok[:, None], u_rows, brake)
        infeasible[rows] = ~ok
    return BarrierResult(u, bad, infeasible, u_nom)


def prune_margin_m(vel: np.ndarray, params: DrcaParams) -> float:
    """Segments farther apart than D + this never constrain anyone [m].

    A cooperative pair with segment gap g = D + h leaves each side (h - keep)/2 of slack, keep
    = (1 - s) min(h, band) (:func:`approach_share`, :func:`approach_band_m`; 0 without an
    approach rate); the next tick uses at most |v| dt of it by drifting and u_max (dt^2/2 +
    T dt) by accelerating. With reach = 2 (|v|_max dt + u_max (dt^2/2 + T dt)) the half-plane
    holds for every |u| <= u_max once h - keep >= reach: h >= min(reach/s, reach + (1 - s)
    band). Deadlock breaking looks at gaps within YIELD_RANGE_M of D: the margin covers that.
    """
    tick = params.tick_s
    speed = float(np.sqrt((vel * vel).sum(1)).max(initial=0.0))
    k_q = 0.5 * tick * tick + horizon_s(params) * tick
    reach = 2.0 * (speed * tick + params.u_max_m_s2 * k_q)
    share = approach_share(params)
    if share < 1.0:
        reach = min(reach / share, reach + (1.0 - share) * approach_band_m(params))
    return max(YIELD_RANGE_M, reach) + 0.05


def _pair_constraints(pos: np.ndarray, vel: np.ndarray, i_idx: np.ndarray, j_idx: np.ndarray,
                      active: np.ndarray, tick: float, t_look: float, d_keep: float,
                      prune_m: float | None = None, margin_m: float = 0.0,
                      d_sep_m: np.ndarray | None = None, share: float = 1.0,
                      band_m: float = 0.0) -> tuple[np.ndarray, ...]:
    """Half-planes n.u >= beta, one per directed pair (i, j) with i active.

    d_keep: D of every pair; with d_sep_m ((N,) per-vehicle separation) a pair's D is instead
    the mean of its two plus margin_m. share, band_m: of a gap g = D + h the next tick keeps
    D + (1 - share) min(h, band_m) (:func:`approach_share`). Pairs whose segments are certainly
    farther than D + prune_margin_m apart are left out (their half-planes cannot bind within
    |u| <= u_max: see :func:`prune_margin_m`).
    Returns (nrm (K, 2), beta (K,), own (K,) = i, other (K,) = j, gap (K,) segment distance).
    """
    upper = i_idx < j_idx
    a_idx, b_idx = i_idx[upper], j_idx[upper]
    seg = vel * t_look
    d_pair: float | np.ndarray = d_keep
    if d_sep_m is not None:
        d_pair = 0.5 * (d_sep_m[a_idx] + d_sep_m[b_idx]) + margin_m
    if prune_m is not None and a_idx.size:
        reach = np.sqrt(seg[:, 0] ** 2 + seg[:, 1] ** 2)
        rx, ry = pos[b_idx, 0] - pos[a_idx, 0], pos[b_idx, 1] - pos[a_idx, 1]
        lim = d_pair + prune_m + reach[a_idx] + reach[b_idx]
        near = rx * rx + ry * ry < lim * lim
        a_idx, b_idx = a_idx[near], b_idx[near]
        if isinstance(d_pair, np.ndarray):
            d_pair = d_pair[near]
    c_a, c_b = segment_closest(pos[a_idx], seg[a_idx], pos[b_idx], seg[b_idx])
    diff = c_a - c_b
    gap = np.linalg.norm(diff, axis=1)
    # Touching segments (invariant already broken) have no separating direction: use centres.
    centre = pos[a_idx] - pos[b_idx]
    fallback = np.where(np.linalg.norm(centre, axis=1, keepdims=True) > EPS, centre,
                        np.array([1.0, 0.0]))
    dirn = np.where(gap[:, None] > EPS, diff, fallback)
    dirn = dirn / np.linalg.norm(dirn, axis=1, keepdims=True)
    mid_proj = (dirn * 0.5 * (c_a + c_b)).sum(1)
    # Never ask for more than braking gives (gap), except in real danger: a pair whose segments
    # a lagging vehicle let come within RESTORE_BELOW_M of d_sep is pushed back by RESTORE_M per
    # tick (the ideal double integrator never gets there: the certificate keeps gap >= D).
    danger = gap < d_pair - margin_m + RESTORE_BELOW_M
    keep_d = np.minimum(np.where(danger, gap + RESTORE_M, gap), d_pair)
    if share < 1.0:   # the exponential barrier: keep all but share of the excess (in the band)
        keep_d = keep_d + (1.0 - share) * np.clip(gap - d_pair, 0.0, band_m)
    coop = active[a_idx] & active[b_idx]
    # Side a (normal +dirn) and side b (normal -dirn); a non-cooperative partner's side is all
    # the other's: its bound is then measured from the partner's closest point.
    bound_a = np.where(coop, mid_proj + 0.5 * keep_d, (dirn * c_b).sum(1) + keep_d)
    bound_b = np.where(coop, -mid_proj + 0.5 * keep_d, -(dirn * c_a).sum(1) + keep_d)
    own = np.concatenate([a_idx, b_idx])
    other = np.concatenate([b_idx, a_idx])
    nrm = np.concatenate([dirn, -dirn])
    bound = np.concatenate([bound_a, bound_b])
    gap2 = np.concatenate([gap, gap])
    mask = active[own]
    own, other, nrm, bound, gap2 = own[mask], other[mask], nrm[mask], bound[mask], gap2[mask]
    # Ends of the next segment: p' = p + v dt + dt^2/2 u, q' = p' + T (v + u dt).
    p0, v0 = pos[own], vel[own]
    k_p, k_q = 0.5 * tick * tick, 0.5 * tick * tick + t_look * tick
    beta_p = (bound - (nrm * (p0 + v0 * tick)).sum(1)) / k_p
    beta_q = (bound - (nrm * (p0 + v0 * (tick + t_look))).sum(1)) / k_q
    return nrm, np.maximum(beta_p, beta_q), own, other, gap2


def _speed_constraint(vel: np.ndarray, params: DrcaParams) -> tuple[np.ndarray, np.ndarray]:
    """Half-plane n.u >= beta per vehicle keeping |v + u dt| <= s_max for |u| <= u_max.

    |v'|^2 = |v|^2 + 2 dt v.u + dt^2 |u|^2; with c = s_max^2 - |v|^2 - dt^2 u_max^2, requiring
    v.u <= c / (2 (dt + lag)) when c > 0 (starts early on a lagging vehicle) and c / (2 dt)
    otherwise is sufficient, and braking satisfies it for every |v| <= s_max (a_brake s_max >=
    dt u_max^2 / 2). Vehicles at rest get an empty constraint.
    """
    tick, u_a, s_max = params.tick_s, params.u_max_m_s2, params.s_max_m_s
    speed = np.linalg.norm(vel, axis=1)
    num = s_max**2 - speed**2 - (tick * u_a) ** 2
    # Room left: spread over tick + lag (start early on a lagging vehicle); none left: within
    # this tick (the stricter of the two either way).
    rhs = np.where(num > 0, num / (2.0 * (tick + params.barrier_lag_s)), num / (2.0 * tick))
    moving = speed > EPS
    with np.errstate(all="ignore"):
        unit = np.where(moving[:, None], vel / np.where(moving, speed, 1.0)[:, None], 0.0)
        beta = np.where(moving, -rhs / np.where(moving, speed, 1.0), -1.0)
    return -unit, beta


def _nominal(u_d: np.ndarray, intent: np.ndarray, turning: np.ndarray, active: np.ndarray,
             params: DrcaParams, gain_s: float) -> np.ndarray:
    """u_d toward the desired velocity turned to the ``turn`` side, in the disc |u| <= u_max.

    While a vehicle is in conflict (DRCA's cone test) its desired velocity v_d is rotated by
    barrier_turn_deg to the ``turn`` side: u = u_d + (R v_d - v_d)/gain. All vehicles turn the
    same way, so symmetric traffic circulates (a roundabout) instead of meeting head-on; a
    vehicle that does not want to move (v_d = 0) gets no bias, so hovering ones stay put.
    """
    u_a = params.u_max_m_s2
    ang = np.radians(params.barrier_turn_deg) * (1.0 if params.turn == "left" else -1.0)
    c, s = np.cos(ang), np.sin(ang)
    # R(ang) counter-clockwise seen from above in (north, east): north -> west for +90 deg.
    rot = np.stack([c * intent[:, 0] + s * intent[:, 1], -s * intent[:, 0] + c * intent[:, 1]],
                   axis=1)
    on = active & turning
    u_nom = np.where(on[:, None], u_d + (rot - intent) / gain_s, u_d)
    norm = np.linalg.norm(u_nom, axis=1, keepdims=True)
    return np.where(norm > u_a, u_nom * (u_a / np.where(norm > 0, norm, 1.0)), u_nom)


def _blocked(pos: np.ndarray, vel: np.ndarray, intent: np.ndarray, own: np.ndarray,
             other: np.ndarray, gap: np.ndarray, active: np.ndarray, params: DrcaParams,
             d_keep: np.ndarray) -> np.ndarray:
    """(N,) bool: wants to move, slower than BLOCKED_SPEED_SHARE |v_d|, a close one ahead."""
    want = np.linalg.norm(intent, axis=1)
    slow = active & (want >= params.hover_speed_m_s) & (
        np.linalg.norm(vel, axis=1) < BLOCKED_SPEED_SHARE * want)
    close = gap < d_keep + YIELD_RANGE_M
    ahead = ((pos[other] - pos[own]) * intent[own]).sum(1) > 0
    blocked = np.zeros(pos.shape[0], bool)
    blocked[own[close & ahead & slow[own]]] = True
    return blocked


def _yield(u_nom: np.ndarray, pos: np.ndarray, intent: np.ndarray, nrm: np.ndarray,
           own: np.ndarray, other: np.ndarray, gap: np.ndarray, active: np.ndarray,
           blocked: np.ndarray, params: DrcaParams, d_keep: np.ndarray,
           priority: np.ndarray) -> np.ndarray:
    """Deadlock breaking by a fixed priority (``priority``: higher goes first).

    A vehicle is *blocked* (:func:`_blocked`) when it wants to move (|v_d| >= hover speed), is
    slower than
    BLOCKED_SPEED_SHARE |v_d|, and has a neighbour within YIELD_RANGE_M of D ahead of it (toward
    v_d). A blocked vehicle with a blocked close neighbour of higher priority yields: its nominal
    becomes u_max/2 straight away from those neighbours, so the jam opens in a fixed order. A
    close vehicle right ahead of a blocked one that is not blocked itself (hovering, say) steps
    sideways out of its path at u_max/2, and returns to its own goal once the other has passed.
    """
    n = pos.shape[0]
    close = gap < d_keep + YIELD_RANGE_M
    ahead = ((pos[other] - pos[own]) * intent[own]).sum(1) > 0
    give = close & blocked[own] & blocked[other] & (priority[other] > priority[own])
    # A vehicle that is not blocked itself and stands right ahead of a blocked one steps out of
    # its way: sideways from the blocked vehicle's desired path (to the turn side if dead ahead).
    way = close & ahead & blocked[own] & ~blocked[other] & active[other]
    if not (give.any() or way.any()):
        return u_nom
    away = np.zeros((n, 2))
    np.add.at(away, own[give], nrm[give])
    if way.any():
        i_w, j_w = own[way], other[way]
        head = intent[i_w] / np.linalg.norm(intent[i_w], axis=1, keepdims=True)
        rel = pos[j_w] - pos[i_w]
        side = rel - (rel * head).sum(1, keepdims=True) * head
        turn = (1.0 if params.turn == "left" else -1.0) * np.stack(
            [head[:, 1], -head[:, 0]], axis=1)
        size = np.linalg.norm(side, axis=1, keepdims=True)
        side = np.where(size > 0.05, side / np.where(size > 0, size, 1.0), turn)
        np.add.at(away, j_w, side)
    size = np.linalg.norm(away, axis=1, keepdims=True)
    yielding = size[:, 0] > EPS
    with np.errstate(all="ignore"):
        back = 0.5 * params.u_max_m_s2 * away / np.where(size > EPS, size, 1.0)
    return np.where(yielding[:, None], back, u_nom)


def _solve(rows: np.ndarray, u_nom: np.ndarray, own: np.ndarray, nrm: np.ndarray,
           beta: np.ndarray, s_nrm: np.ndarray, s_beta: np.ndarray,
           u_a: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact 2-D QP per row vehicle: nearest point to u_nom in the intersection of half-planes.

    Returns (u (V, 2), ok (V,)); ok False where no candidate is feasible.
    """
    v = len(rows)
    slot = np.full(u_nom.shape[0], -1)
    slot[rows] = np.arange(v)
    loc = slot[own]
    counts = np.bincount(loc, minlength=v)
    k_pair = int(counts.max(initial=0))
    k_tot = k_pair + 1 + len(_OCT)
    cn = np.zeros((v, k_tot, 2))
    cb = np.full((v, k_tot), -1.0)       # padding: 0.u >= -1, always true
    if k_pair:
        order = np.argsort(loc, kind="stable")
        loc_s = loc[order]
        starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
        col = np.arange(len(loc_s)) - starts[loc_s]
        cn[loc_s, col] = nrm[order]
        cb[loc_s, col] = beta[order]
    cn[:, k_pair] = s_nrm[rows]
    cb[:, k_pair] = s_beta[rows]
    cn[:, k_pair + 1:] = -_OCT
    cb[:, k_pair + 1:] = -u_a * np.cos(np.pi / 8)
    u0 = u_nom[rows]
    # The optimum has one or two active lines, at least one of them broken by u0 (else u0 would
    # solve the problem of the active lines alone). One: it is the projection of u0 on that
    # line, and a feasible projection on a broken line is the optimum (the feasible set lies in
    # that line's half-plane; on an unbroken line it is u0 itself). So first the projections;
    # the corners only for the rows left, and only those of a broken line with any other.
    viol = np.maximum(cb - (cn * u0[:, None, :]).sum(2), 0.0)
    proj = u0[:, None, :] + viol[:, :, None] * cn                           # (V, K, 2)
    proj_cost = np.where(_feasible(proj, cn, cb), (viol * viol), np.inf)
    best = np.argmin(proj_cost, axis=1)
    u = proj[np.arange(v), best]
    ok = np.isfinite(proj_cost[np.arange(v), best])
    left = np.flatnonzero(~ok)
    if left.size:
        u[left], ok[left] = _corner_solve(u0[left], cn[left], cb[left], viol[left] > 0.0)
    return u, ok


def _feasible(cand: np.ndarray, cn: np.ndarray, cb: np.ndarray) -> np.ndarray:
    """(V, C) bool: candidate c of row v meets every half-plane of row v (cand (V, C, 2))."""
    lhs = np.matmul(cand, cn.transpose(0, 2, 1))       # (V, C, K); 4-5x einsum's speed here
    feasible: np.ndarray = np.all(lhs >= cb[:, None, :] - TOL_M_S2, axis=2)
    return feasible


def _corner_solve(u0: np.ndarray, cn: np.ndarray, cb: np.ndarray,
                  broken: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The nearest feasible intersection of a line u0 breaks with any other line, per row."""
    v, k_tot = cb.shape
    m = int(broken.sum(1).max())
    # Each row's broken lines first (a stable argsort); a row with fewer has unbroken lines in
    # the rest of its m columns, masked out below.
    first = np.argsort(~broken, axis=1, kind="stable")[:, :m]                 # (V, m)
    ia = np.repeat(first, k_tot, axis=1)                                      # (V, m K)
    ib = np.tile(np.arange(k_tot), (v, m))
    rows = np.arange(v)[:, None]
    na, nb, ba, bb = cn[rows, ia], cn[rows, ib], cb[rows, ia], cb[rows, ib]
    det = na[..., 0] * nb[..., 1] - na[..., 1] * nb[..., 0]
    ok_det = (np.abs(det) > 1e-9) & broken[rows, ia]
    sdet = np.where(ok_det, det, 1.0)
    cx = (ba * nb[..., 1] - bb * na[..., 1]) / sdet
    cy = (na[..., 0] * bb - nb[..., 0] * ba) / sdet
    corner = np.stack([cx, cy], axis=2)
    feasible = ok_det & _feasible(corner, cn, cb)
    cost = np.where(feasible, ((corner - u0[:, None, :]) ** 2).sum(2), np.inf)
    best = np.argmin(cost, axis=1)
    return corner[np.arange(v), best], np.isfinite(cost[np.arange(v), best])
