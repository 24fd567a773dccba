"""The barrier maneuver compiled with numba: ``gcs.core.drca.step`` with ``maneuver = "barrier"``.

The numpy implementation (gcs/core/barrier.py, through gcs/core/drca.py) is the reference;
:func:`step` returns the same :class:`~gcs.core.drca.DrcaResult` to 1e-9
(tests/property/test_barrier_kernel.py, tests/scenarios/test_kernel_scenarios.py). The same
float operations in the same order, per vehicle and per pair instead of per array:

* the in-bound pairs from the shared compiled search (gcs/kernels/pairs_numba.py), each
  unordered pair once: DRCA's flags (the cone test is symmetric), both directions of the
  liveness bias's intent test, the pair's two half-planes;
* the filter's QP per vehicle whose nominal breaks a half-plane: the projections on its broken
  lines first, then the corners of a broken line with any other (barrier._solve), over its own
  lines only (the reference pads every row to the longest; padding never binds).

What may differ is the order of floating sums over a vehicle's neighbours (deadlock breaking's
``away``, a few ulps) and, where two candidates of the QP tie exactly, which one is taken (the
same point). Compiled code is cached as gcs/kernels/drca_numba.py's is.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from gcs.core import barrier, drca
from gcs.core.params import DrcaParams
from gcs.kernels import LastParams, drca_numba, unsupported_fields
from gcs.kernels.drca_numba import _inside
from gcs.kernels.pairs_numba import pair_list

EPS, EPS_SQ, TOL = barrier.EPS, barrier.EPS_SQ, barrier.TOL_M_S2
RESTORE_M, RESTORE_BELOW_M = barrier.RESTORE_M, barrier.RESTORE_BELOW_M
BLOCKED_SPEED_SHARE, YIELD_RANGE_M = barrier.BLOCKED_SPEED_SHARE, barrier.YIELD_RANGE_M
MODE_FREE, MODE_MAINTAIN, MODE_MANEUVER = drca.MODE_FREE, drca.MODE_MAINTAIN, drca.MODE_MANEUVER
#: Present vehicles up to which every pair is tested (as gcs/kernels/drca_numba.py).
DENSE_MAX_N = drca_numba.DENSE_MAX_N
#: The octagon |u| <= u_max is inscribed in: normals and offset, as barrier._solve builds them.
OCT_NRM = np.ascontiguousarray(-barrier._OCT)

#: DrcaParams fields this kernel implements (or that do not enter drca.step).
IMPLEMENTED_FIELDS = drca_numba.IMPLEMENTED_FIELDS | frozenset({
    "maneuver", "barrier_margin_m", "barrier_brake_m_s2", "barrier_lag_s", "barrier_turn_deg",
    "barrier_bias_horizon_s", "barrier_approach_s", "vel_tau_s"})


@LastParams
def unsupported(params: DrcaParams) -> tuple[str, ...]:
    """``name=value`` of each DrcaParams field set away from its default that this kernel lacks."""
    return unsupported_fields(params, IMPLEMENTED_FIELDS)


@numba.njit(cache=True, nogil=True, inline="always")
def _clip01(x):
    return min(max(x, 0.0), 1.0)


@numba.njit(cache=True, nogil=True)
def _closest(p1x, p1y, d1x, d1y, p2x, p2y, d2x, d2y):
    """barrier.segment_closest for one pair: the closest points (c1, c2)."""
    rx, ry = p1x - p2x, p1y - p2y
    a = d1x * d1x + d1y * d1y
    e = d2x * d2x + d2y * d2y
    f = d2x * rx + d2y * ry
    c = d1x * rx + d1y * ry
    b = d1x * d2x + d1y * d2y
    a_ok, e_ok = a > EPS_SQ, e > EPS_SQ
    safe_a = a if a_ok else 1.0
    safe_e = e if e_ok else 1.0
    denom = a * e - b * b
    s = _clip01((b * f - c * e) / (denom if denom > 0 else 1.0)) \
        if denom > EPS_SQ * (a + e) else 0.0
    t = (b * s + f) / safe_e
    if t < 0:
        s = _clip01(-c / safe_a)
    elif t > 1:
        s = _clip01((b - c) / safe_a)
    t = _clip01(t)
    if not a_ok:
        s = 0.0
    elif not e_ok:
        s = _clip01(-c / safe_a)
    if not e_ok:
        t = 0.0
    elif not a_ok:
        t = _clip01(f / safe_e)
    return p1x + s * d1x, p1y + s * d1y, p2x + t * d2x, p2y + t * d2y


@numba.njit(cache=True, nogil=True)
def _intent_hit(pos, vel, intent, i, j, d_pair, horizon):
    """barrier.intent_conflict's test of the directed pair (i, j)."""
    rx, ry = pos[j, 0] - pos[i, 0], pos[j, 1] - pos[i, 1]
    wx, wy = intent[i, 0] - vel[j, 0], intent[i, 1] - vel[j, 1]
    if not _inside(rx, ry, wx, wy, d_pair):
        return False
    dot = rx * wx + ry * wy
    w_sq = wx * wx + wy * wy
    disc = max(dot * dot - w_sq * max(rx * rx + ry * ry - d_pair * d_pair, 0.0), 0.0)
    t_s = (dot - math.sqrt(disc)) / (w_sq if w_sq > EPS_SQ else 1.0)
    return max(t_s, 0.0) < horizon


@numba.njit(cache=True, nogil=True)
def _constraints(pos, vel, running, d_veh, lo, hi, sc):
    """barrier._pair_constraints: (own, other, nx, ny, beta, gap), each pair's two sides (a
    running row's only) one after the other."""
    tick, t_look, margin, prune_m, share, band = sc
    m = lo.shape[0]
    k_max = 2 * m
    own, other = np.empty(k_max, np.int64), np.empty(k_max, np.int64)
    cnx, cny, cbeta, cgap = np.empty(k_max), np.empty(k_max), np.empty(k_max), np.empty(k_max)
    k_p, k_q = 0.5 * tick * tick, 0.5 * tick * tick + t_look * tick
    k = 0
    for p in range(m):
        a, b = lo[p], hi[p]
        sax, say = vel[a, 0] * t_look, vel[a, 1] * t_look
        sbx, sby = vel[b, 0] * t_look, vel[b, 1] * t_look
        d_pair = 0.5 * (d_veh[a] + d_veh[b]) + margin
        rx, ry = pos[b, 0] - pos[a, 0], pos[b, 1] - pos[a, 1]
        lim = d_pair + prune_m + math.sqrt(sax * sax + say * say) \
            + math.sqrt(sbx * sbx + sby * sby)
        if not rx * rx + ry * ry < lim * lim:
            continue
        cax, cay, cbx, cby = _closest(pos[a, 0], pos[a, 1], sax, say,
                                      pos[b, 0], pos[b, 1], sbx, sby)
        dx, dy = cax - cbx, cay - cby
        gap = math.sqrt(dx * dx + dy * dy)
        if not gap > EPS:       # touching segments: the centres, or north
            dx, dy = pos[a, 0] - pos[b, 0], pos[a, 1] - pos[b, 1]
            if not math.sqrt(dx * dx + dy * dy) > EPS:
                dx, dy = 1.0, 0.0
        norm = math.sqrt(dx * dx + dy * dy)
        dx, dy = dx / norm, dy / norm
        mid_proj = dx * 0.5 * (cax + cbx) + dy * 0.5 * (cay + cby)
        danger = gap < d_pair - margin + RESTORE_BELOW_M
        keep_d = min(gap + RESTORE_M if danger else gap, d_pair)
        if share < 1.0:
            keep_d = keep_d + (1.0 - share) * min(max(gap - d_pair, 0.0), band)
        if running[a] and running[b]:
            bound_a = mid_proj + 0.5 * keep_d
            bound_b = -mid_proj + 0.5 * keep_d
        else:
            bound_a = (dx * cbx + dy * cby) + keep_d
            bound_b = -(dx * cax + dy * cay) + keep_d
        if running[a]:
            own[k], other[k], cnx[k], cny[k], cgap[k] = a, b, dx, dy, gap
            cbeta[k] = _beta(pos, vel, a, dx, dy, bound_a, tick, t_look, k_p, k_q)
            k += 1
        if running[b]:
            own[k], other[k], cnx[k], cny[k], cgap[k] = b, a, -dx, -dy, gap
            cbeta[k] = _beta(pos, vel, b, -dx, -dy, bound_b, tick, t_look, k_p, k_q)
            k += 1
    return own[:k], other[:k], cnx[:k], cny[:k], cbeta[:k], cgap[:k]


@numba.njit(cache=True, nogil=True, inline="always")
def _beta(pos, vel, i, nx, ny, bound, tick, t_look, k_p, k_q):
    """The half-plane's offset on u for both ends of i's next segment (the stricter)."""
    beta_p = (bound - (nx * (pos[i, 0] + vel[i, 0] * tick)
                       + ny * (pos[i, 1] + vel[i, 1] * tick))) / k_p
    beta_q = (bound - (nx * (pos[i, 0] + vel[i, 0] * (tick + t_look))
                       + ny * (pos[i, 1] + vel[i, 1] * (tick + t_look)))) / k_q
    return max(beta_p, beta_q)


@numba.njit(cache=True, nogil=True)
def _feasible(x, y, ln, lb, n_lines):
    for k in range(n_lines):
        if not x * ln[k, 0] + y * ln[k, 1] >= lb[k] - TOL:
            return False
    return True


@numba.njit(cache=True, nogil=True)
def _solve_one(u0x, u0y, ln, lb, n_lines):
    """barrier._solve for one vehicle over its lines: (ux, uy, ok)."""
    best, bx, by = np.inf, 0.0, 0.0
    viol = np.empty(n_lines)
    for k in range(n_lines):
        viol[k] = max(lb[k] - (ln[k, 0] * u0x + ln[k, 1] * u0y), 0.0)
    for k in range(n_lines):
        if viol[k] > 0.0:
            px, py = u0x + viol[k] * ln[k, 0], u0y + viol[k] * ln[k, 1]
            cost = viol[k] * viol[k]
            if cost < best and _feasible(px, py, ln, lb, n_lines):
                best, bx, by = cost, px, py
    if best < np.inf:
        return bx, by, True
    for a in range(n_lines):
        if not viol[a] > 0.0:
            continue
        for b in range(n_lines):
            det = ln[a, 0] * ln[b, 1] - ln[a, 1] * ln[b, 0]
            if not abs(det) > 1e-9:
                continue
            cx = (lb[a] * ln[b, 1] - lb[b] * ln[a, 1]) / det
            cy = (ln[a, 0] * lb[b] - ln[b, 0] * lb[a]) / det
            cost = (cx - u0x) ** 2 + (cy - u0y) ** 2
            if cost < best and _feasible(cx, cy, ln, lb, n_lines):
                best, bx, by = cost, cx, cy
    return bx, by, best < np.inf


@numba.njit(cache=True, nogil=True)
def _kernel(pos, vel, u_d, intent, active, present, d_veh, priority, oct_nrm, sc, body,
            dense_max):
    (gamma, u_a, tick, t_look, margin, share, band, s_max, brake, lag, hover, horizon, gain,
     rot_c, rot_s, turn_sign, oct_b) = sc
    n = pos.shape[0]
    running = active & present
    speed, want = np.empty(n), np.empty(n)      # |v|, |v_d|
    for i in range(n):
        speed[i] = math.sqrt(vel[i, 0] * vel[i, 0] + vel[i, 1] * vel[i, 1])
        want[i] = math.sqrt(intent[i, 0] * intent[i, 0] + intent[i, 1] * intent[i, 1])
    # DRCA's axes and the clipped u_d (drca.step), the thesis kernel's way.
    u_d_box = np.empty((n, 2))
    for i in range(n):
        t0, t1, n0, n1 = 1.0, 0.0, 0.0, 1.0
        s = speed[i]
        if body and s >= hover:
            t0, t1 = vel[i, 0] / s, vel[i, 1] / s
            n0, n1 = t1, -t0
        ud_t = min(max(u_d[i, 0] * t0 + u_d[i, 1] * t1, -u_a), u_a)
        ud_n = min(max(u_d[i, 0] * n0 + u_d[i, 1] * n1, -u_a), u_a)
        u_d_box[i, 0], u_d_box[i, 1] = ud_t * t0 + ud_n * n0, ud_t * t1 + ud_n * n1
    lo, hi = pair_list(pos, present, gamma, dense_max)
    # DRCA's flags (symmetric in the pair) and the liveness bias's trigger (directed).
    in_bound, collision = np.zeros(n, np.bool_), np.zeros(n, np.bool_)
    hit_any, turning = np.zeros(n, np.bool_), np.zeros(n, np.bool_)
    nearest = np.full(n, np.inf)
    wants = np.empty(n, np.bool_)
    for i in range(n):
        wants[i] = intent[i, 0] * intent[i, 0] + intent[i, 1] * intent[i, 1] >= hover * hover
    for p in range(lo.shape[0]):
        a, b = lo[p], hi[p]
        rx, ry = pos[b, 0] - pos[a, 0], pos[b, 1] - pos[a, 1]
        vx, vy = vel[a, 0] - vel[b, 0], vel[a, 1] - vel[b, 1]
        d_pair = 0.5 * (d_veh[a] + d_veh[b])
        dist = math.sqrt(rx * rx + ry * ry)
        hit = _inside(rx, ry, vx, vy, d_pair)
        for i in (a, b):
            in_bound[i] = True
            nearest[i] = min(nearest[i], dist)
            if dist < d_pair:
                collision[i] = True
            if hit:
                hit_any[i] = True
        for i, j in ((a, b), (b, a)):
            if not turning[i] and wants[i] and (wants[j] or not running[j]) \
                    and _intent_hit(pos, vel, intent, i, j, 0.5 * (d_veh[i] + d_veh[j]),
                                    horizon):
                turning[i] = True
    # barrier.prune_margin_m
    v_max = speed.max() if n else 0.0
    reach = 2.0 * (v_max * tick + u_a * (0.5 * tick * tick + t_look * tick))
    if share < 1.0:
        reach = min(reach / share, reach + (1.0 - share) * band)
    prune_m = max(YIELD_RANGE_M, reach) + 0.05
    own, other, cnx, cny, cbeta, cgap = _constraints(
        pos, vel, running, d_veh, lo, hi,
        (tick, t_look, margin, prune_m, share, band))
    n_k = own.shape[0]
    # barrier._blocked
    slow = np.empty(n, np.bool_)
    for i in range(n):
        slow[i] = running[i] and want[i] >= hover and speed[i] < BLOCKED_SPEED_SHARE * want[i]
    close, ahead = np.empty(n_k, np.bool_), np.empty(n_k, np.bool_)
    blocked = np.zeros(n, np.bool_)
    for k in range(n_k):
        i, j = own[k], other[k]
        close[k] = cgap[k] < 0.5 * (d_veh[i] + d_veh[j]) + margin + YIELD_RANGE_M
        ahead[k] = ((pos[j, 0] - pos[i, 0]) * intent[i, 0]
                    + (pos[j, 1] - pos[i, 1]) * intent[i, 1]) > 0
        if close[k] and ahead[k] and slow[i]:
            blocked[i] = True
    # barrier._nominal
    u_nom = np.empty((n, 2))
    for i in range(n):
        ux, uy = u_d_box[i, 0], u_d_box[i, 1]
        if running[i] and (turning[i] or blocked[i]):
            ix, iy = intent[i, 0], intent[i, 1]
            ux = ux + (rot_c * ix + rot_s * iy - ix) / gain
            uy = uy + (-rot_s * ix + rot_c * iy - iy) / gain
        norm = math.sqrt(ux * ux + uy * uy)
        if norm > u_a:
            ux, uy = ux * (u_a / norm), uy * (u_a / norm)
        u_nom[i, 0], u_nom[i, 1] = ux, uy
    # barrier._yield: first every give, then every way (the reference's order of sums)
    away = np.zeros((n, 2))
    for k in range(n_k):
        i, j = own[k], other[k]
        if close[k] and blocked[i] and blocked[j] and priority[j] > priority[i]:
            away[i, 0] += cnx[k]
            away[i, 1] += cny[k]
    for k in range(n_k):
        i, j = own[k], other[k]
        if close[k] and ahead[k] and blocked[i] and not blocked[j] and running[j]:
            h = want[i]
            hx, hy = intent[i, 0] / h, intent[i, 1] / h
            relx, rely = pos[j, 0] - pos[i, 0], pos[j, 1] - pos[i, 1]
            along = relx * hx + rely * hy
            sx, sy = relx - along * hx, rely - along * hy
            size = math.sqrt(sx * sx + sy * sy)
            if size > 0.05:
                sx, sy = sx / size, sy / size
            else:
                sx, sy = turn_sign * hy, turn_sign * -hx
            away[j, 0] += sx
            away[j, 1] += sy
    for i in range(n):
        size = math.sqrt(away[i, 0] * away[i, 0] + away[i, 1] * away[i, 1])
        if size > EPS:
            u_nom[i, 0] = 0.5 * u_a * away[i, 0] / size
            u_nom[i, 1] = 0.5 * u_a * away[i, 1] / size
    # barrier._speed_constraint and the nominal's test
    s_nrm, s_beta = np.empty((n, 2)), np.empty(n)
    bad = np.zeros(n, np.bool_)
    for i in range(n):
        s = speed[i]
        num = s_max * s_max - s * s - (tick * u_a) * (tick * u_a)
        rhs = num / (2.0 * (tick + lag)) if num > 0 else num / (2.0 * tick)
        if s > EPS:
            s_nrm[i, 0], s_nrm[i, 1] = -(vel[i, 0] / s), -(vel[i, 1] / s)
            s_beta[i] = -rhs / s
        else:
            s_nrm[i, 0], s_nrm[i, 1], s_beta[i] = -0.0, -0.0, -1.0
        if s_nrm[i, 0] * u_nom[i, 0] + s_nrm[i, 1] * u_nom[i, 1] - s_beta[i] < -TOL:
            bad[i] = True
    counts = np.zeros(n, np.int64)
    for k in range(n_k):
        if cnx[k] * u_nom[own[k], 0] + cny[k] * u_nom[own[k], 1] - cbeta[k] < -TOL:
            bad[own[k]] = True
    for i in range(n):
        bad[i] = bad[i] and running[i]
    # Each bad row's lines: its half-planes that can bind in the disc, speed, the octagon.
    for k in range(n_k):
        if bad[own[k]] and cbeta[k] > -u_a:
            counts[own[k]] += 1
    start = np.zeros(n + 1, np.int64)
    for i in range(n):
        start[i + 1] = start[i] + counts[i]
    fill = start[:-1].copy()
    line_k = np.empty(start[n], np.int64)
    for k in range(n_k):
        if bad[own[k]] and cbeta[k] > -u_a:
            line_k[fill[own[k]]] = k
            fill[own[k]] += 1
    u = u_nom.copy()
    infeasible = np.zeros(n, np.bool_)
    n_oct = oct_nrm.shape[0]
    width = 1 + n_oct + (counts.max() if n else 0)
    ln, lb = np.empty((width, 2)), np.empty(width)
    for i in range(n):
        if not bad[i]:
            continue
        m = 0
        for q in range(start[i], start[i + 1]):
            k = line_k[q]
            ln[m, 0], ln[m, 1], lb[m] = cnx[k], cny[k], cbeta[k]
            m += 1
        ln[m, 0], ln[m, 1], lb[m] = s_nrm[i, 0], s_nrm[i, 1], s_beta[i]
        m += 1
        for q in range(n_oct):
            ln[m, 0], ln[m, 1], lb[m] = oct_nrm[q, 0], oct_nrm[q, 1], oct_b
            m += 1
        ux, uy, ok = _solve_one(u_nom[i, 0], u_nom[i, 1], ln, lb, m)
        if not ok:                          # barrier.brake_accel
            if speed[i] > brake * tick:
                ux, uy = -brake * vel[i, 0] / speed[i], -brake * vel[i, 1] / speed[i]
            else:
                ux, uy = -vel[i, 0] / tick, -vel[i, 1] / tick
            infeasible[i] = True
        u[i, 0], u[i, 1] = ux, uy
    mode = np.full(n, MODE_FREE, np.int8)
    conflict = np.zeros(n, np.bool_)
    for i in range(n):
        conflict[i] = hit_any[i] and not collision[i]
        if running[i]:
            mode[i] = MODE_MANEUVER if bad[i] else (MODE_MAINTAIN if in_bound[i] else MODE_FREE)
    return u, mode, in_bound, conflict, collision, u_d_box, nearest, 2 * lo.shape[0], \
        infeasible


def step(pos_ne_m: np.ndarray, vel_ne_m_s: np.ndarray, u_d_ne_m_s2: np.ndarray,
         params: DrcaParams, *, active: np.ndarray | None = None,
         present: np.ndarray | None = None, d_sep_m: np.ndarray | None = None,
         vel_des_ne_m_s: np.ndarray | None = None, gain_s: float | None = None,
         priority: np.ndarray | None = None, dense_max_n: int = DENSE_MAX_N) -> drca.DrcaResult:
    """:func:`gcs.core.drca.step` for ``maneuver = "barrier"``, compiled: same arguments, same
    result. dense_max_n: as gcs.kernels.drca_numba.step's."""
    missing = unsupported(params)
    if missing or params.maneuver != "barrier":
        raise ValueError("the numba barrier kernel does not implement "
                         f"{', '.join(missing) or 'maneuver=' + repr(params.maneuver)}")
    pos = np.ascontiguousarray(pos_ne_m, dtype=np.float64)
    vel = np.ascontiguousarray(vel_ne_m_s, dtype=np.float64)
    u_d = np.ascontiguousarray(u_d_ne_m_s2, dtype=np.float64)
    n_veh = pos.shape[0] if pos.ndim == 2 else -1
    if pos.shape != (n_veh, 2) or vel.shape != pos.shape or u_d.shape != pos.shape \
            or not drca_numba._all_finite(pos, vel, u_d):
        drca._check_inputs(pos, vel, u_d)   # raises the reference's error
    intent = vel if vel_des_ne_m_s is None else np.ascontiguousarray(vel_des_ne_m_s, np.float64)
    gain = params.vel_tau_s if gain_s is None else float(gain_s)
    out = _kernel(pos, vel, u_d, intent, *kernel_args(params, n_veh, active, present, d_sep_m,
                                                      priority, gain, dense_max_n))
    return result(out, params)


def kernel_args(params: DrcaParams, n_veh: int, active: np.ndarray | None,
                present: np.ndarray | None, d_sep_m: np.ndarray | None,
                priority: np.ndarray | None, gain_s: float,
                dense_max_n: int = DENSE_MAX_N) -> tuple[object, ...]:
    """_kernel's arguments after the four state arrays (the masks filled in, the scalars):
    :func:`step`'s, and gcs/kernels/command_numba.py's fused path's."""
    mask = drca_numba._mask
    rank = (np.arange(n_veh, dtype=np.int64) if priority is None
            else mask(priority, n_veh, "priority", np.int64, 0))
    return (mask(active, n_veh, "active", np.bool_, True),
            mask(present, n_veh, "present", np.bool_, True),
            mask(d_sep_m, n_veh, "d_sep_m", np.float64, params.d_sep_m), rank, OCT_NRM,
            _scalars(params, gain_s), params.decomposition == "body", int(dense_max_n))


def result(out: tuple[np.ndarray, ...], params: DrcaParams) -> drca.DrcaResult:
    """The DrcaResult of one _kernel call's outputs."""
    u_ne, mode, in_bound, conflict, collision, u_d_box, nearest, n_pairs, infeasible = out
    full = np.full((len(u_ne), 2), params.eps_m_s)
    return drca.DrcaResult(
        u_ne_m_s2=u_ne, mode=mode, in_bound=in_bound, conflict=conflict, collision=collision,
        p_plus=full, p_minus=full.copy(), u_d_box_ne_m_s2=u_d_box, nearest_m=nearest,
        n_pairs=int(n_pairs), infeasible=infeasible)


@LastParams
def _scalars(params: DrcaParams, gain_s: float) -> tuple[float, ...]:
    """The kernel's scalar arguments (the order _kernel unpacks them in)."""
    ang = np.radians(params.barrier_turn_deg) * (1.0 if params.turn == "left" else -1.0)
    return tuple(float(x) for x in (
        params.gamma_m, params.u_max_m_s2, params.tick_s, barrier.horizon_s(params),
        params.barrier_margin_m, barrier.approach_share(params), barrier.approach_band_m(params),
        params.s_max_m_s, params.brake_m_s2, params.barrier_lag_s, params.hover_speed_m_s,
        params.barrier_bias_horizon_s, gain_s, np.cos(ang), np.sin(ang),
        1.0 if params.turn == "left" else -1.0, -params.u_max_m_s2 * np.cos(np.pi / 8)))


def warm_up() -> None:
    """Compile (or load from the cache) the kernel now, so that no control tick pays for it."""
    params = DrcaParams(maneuver="barrier", barrier_approach_s=1.0)
    pos = np.array([[0.0, 0.0], [1.6, 0.1], [50.0, 0.0]])
    vel = np.array([[1.0, 0.0], [-1.0, 0.0], [0.0, 0.0]])
    step(pos, vel, np.zeros((3, 2)), params, vel_des_ne_m_s=vel, dense_max_n=0)
