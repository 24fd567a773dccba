"""DRCA compiled with numba: ``gcs.core.drca.step``'s semantics in one pass over in-bound pairs.

The numpy implementation (gcs/core/drca.py) is the reference; :func:`step` returns the same
:class:`~gcs.core.drca.DrcaResult` (tests/property/test_drca_kernel.py compares the two to 1e-9,
tests/scenarios/test_kernel_scenarios.py every mission flown with each). What differs is how:

* **Neighbour search inside the kernel** (gcs/kernels/pairs_numba.py, shared with the barrier's
  kernel): all pairs below ``DENSE_MAX_N`` present vehicles; above, a cell list. Both find
  exactly the pairs with |r|^2 < gamma^2, each folded into the state as it is found.
* **One cone per unordered pair**: every quantity of the pair (j, i) is bit-exactly the copy or the
  negation of (i, j)'s (r, v, c, e and the inward direction change sign; beta, alpha, |e|^2 do
  not), so each pair's cone is computed once and accumulated into both vehicles.
* **No pair arrays**: p+, p-, the flags, the nearest distance and the hovering rule's nearest
  conflict are reduced per vehicle as the pairs are found (ties broken by the larger index, as
  the reference's stable sort does).
* **The conflict test without angles**, as the reference decides it (gcs.core.barrier.in_cone):
  |beta| < alpha is (r.v)^2 > |v|^2 (|r|^2 - d^2) with r.v > 0 (receding pairs never conflict),
  the same float operations in both, so they agree at the cone's very edge too (no atan2/asin,
  whose numpy SIMD and libm results differ by an ulp there).

This kernel compiles the thesis's maneuver (the barrier's is gcs/kernels/barrier_numba.py):
:func:`unsupported` names the DrcaParams fields it does not implement whose values are not the
default (gcs.kernels then runs numpy).

Compiled code is cached (``cache=True``) in ``$NUMBA_CACHE_DIR`` (gcs/kernels/__init__.py sets
its default); docs/drca.md has the warm-up.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from gcs.core import drca
from gcs.core.params import DrcaParams
from gcs.kernels import LastParams, unsupported_fields
from gcs.kernels.pairs_numba import candidate_windows

EPS = drca.EPS
MODE_FREE, MODE_MAINTAIN, MODE_MANEUVER = drca.MODE_FREE, drca.MODE_MAINTAIN, drca.MODE_MANEUVER

#: Up to this many present vehicles every pair is tested; above, the cell list. Measured (CPU
#: time per step): on the bench's circle the two cost the same near 48 vehicles and the cells
#: save 23 % at 128; on a packed 1.5 m square, where most pairs are in bound anyway, all pairs
#: stay 5-15 % cheaper up to 256.
DENSE_MAX_N = 64

#: DrcaParams fields this kernel implements (or that do not enter drca.step). Any other field
#: must keep its default, or :func:`step` refuses the parameters.
IMPLEMENTED_FIELDS = frozenset({
    "d_sep_m", "s_max_m_s", "u_max_m_s2", "eps_m_s", "dt_s", "gamma_m", "turn", "decomposition",
    "hover_speed_m_s", "rate_hz", "accel_tau_s", "geofence", "kernel"})


@LastParams
def unsupported(params: DrcaParams) -> tuple[str, ...]:
    """``name=value`` of each DrcaParams field set away from its default that this kernel lacks."""
    return unsupported_fields(params, IMPLEMENTED_FIELDS)


@numba.njit(cache=True, nogil=True)
def _all_finite(pos, vel, u_d):
    """The reference's input check, finite part, without three numpy reductions."""
    for arr in (pos, vel, u_d):
        for x in arr.ravel():
            if not math.isfinite(x):
                return False
    return True


@numba.njit(cache=True, nogil=True)
def _inside(rx, ry, vx, vy, d_pair):
    """|beta| < alpha without angles: gcs.core.barrier.in_cone, operation for operation."""
    dot = rx * vx + ry * vy
    return dot > 0 and dot * dot > (vx * vx + vy * vy) * max(rx * rx + ry * ry - d_pair * d_pair,
                                                              0.0)


# Columns of the kernel's per-vehicle state: one row per vehicle, so that a pair touches two
# rows (and the compiled helpers take one array, not a dozen).
X, Y, VX, VY, DSEP, T0, T1, N0, N1 = 0, 1, 2, 3, 4, 5, 6, 7, 8
PP_T, PP_N, PM_T, PM_N, NEAR, BEST_D, BEST_J, BEST_VX, BEST_VY = 9, 10, 11, 12, 13, 14, 15, 16, 17
IN_BOUND, COLLIDE, CONFLICT = 18, 19, 20
N_COLS = 24


@numba.njit(cache=True, nogil=True, inline="always")
def _cone(st, i, j):
    """The collision cone of the directed pair (i, j), as drca._pair_geometry computes it."""
    rx, ry = st[j, X] - st[i, X], st[j, Y] - st[i, Y]
    vx, vy = st[i, VX] - st[j, VX], st[i, VY] - st[j, VY]
    d_pair = 0.5 * (st[i, DSEP] + st[j, DSEP])
    dist = math.sqrt(rx * rx + ry * ry)
    v_norm = math.sqrt(vx * vx + vy * vy)
    if dist > EPS:
        inv_dist = 1.0 / dist
        sin_a = min(d_pair * inv_dist, 1.0)
        cross, dot = rx * vy - ry * vx, rx * vx + ry * vy
        # sgn(beta) with sgn(0) = +1; atan2 itself where cross is a signed zero
        left = cross > 0 if cross != 0 else math.atan2(cross, dot) >= 0
        maneuver = v_norm > EPS and _inside(rx, ry, vx, vy, d_pair)
    else:                       # coincident: no bearing, head-on, the cone a half plane
        inv_dist, sin_a, left, maneuver = 0.0, 1.0, True, v_norm > EPS
    sin_s = sin_a if left else -sin_a
    cos_a = math.sqrt(1.0 - sin_a * sin_a)
    ux, uy = rx * inv_dist, ry * inv_dist
    cx, cy = cos_a * ux - sin_s * uy, sin_s * ux + cos_a * uy
    c_dot_v = cx * vx + cy * vy
    k = c_dot_v if c_dot_v > 0 else 0.0
    ex, ey = vx - k * cx, vy - k * cy
    if v_norm <= EPS:           # at the apex: the cone's axis, cos(alpha)
        inx, iny, limit = ux, uy, cos_a
    else:                       # on an edge: its inward normal
        u_dot_c = ux * cx + uy * cy
        inx, iny, limit = ux - u_dot_c * cx, uy - u_dot_c * cy, 0.0
    return dist, dist < d_pair, maneuver, vx, vy, ex, ey, inx, iny, limit


@numba.njit(cache=True, nogil=True)
def _p_axis(ex, ey, e_sq, inx, iny, limit, ax0, ax1, p_plus, p_minus):
    """One pair's p+ and p- along one axis, folded into the running minima (drca._p_extremes)."""
    if e_sq <= EPS * EPS:
        along = inx * ax0 + iny * ax1
        if -along > limit:
            p_plus = 0.0
        if along > limit:
            p_minus = 0.0
        return p_plus, p_minus
    denom = ex * ax0 + ey * ax1
    if denom != 0:
        p = e_sq / denom
        if p > 0:
            p_plus = min(p_plus, p)
        elif p < 0:
            p_minus = min(p_minus, -p)
    return p_plus, p_minus


@numba.njit(cache=True, nogil=True, inline="always")
def _fold(st, i, partner, sgn, cone):
    """Fold the pair (i, partner) into vehicle i's row; sgn = -1 for the reversed direction."""
    dist, collide, maneuver, vx, vy, ex, ey, inx, iny, limit = cone
    vx, vy, ex, ey, inx, iny = sgn * vx, sgn * vy, sgn * ex, sgn * ey, sgn * inx, sgn * iny
    e_sq = ex * ex + ey * ey
    st[i, PP_T], st[i, PM_T] = _p_axis(ex, ey, e_sq, inx, iny, limit, st[i, T0], st[i, T1],
                                       st[i, PP_T], st[i, PM_T])
    st[i, PP_N], st[i, PM_N] = _p_axis(ex, ey, e_sq, inx, iny, limit, st[i, N0], st[i, N1],
                                       st[i, PP_N], st[i, PM_N])
    st[i, IN_BOUND] = 1.0
    if collide:
        st[i, COLLIDE] = 1.0
    if maneuver:
        st[i, CONFLICT] = 1.0
        if dist < st[i, BEST_D] or (dist == st[i, BEST_D] and partner > st[i, BEST_J]):
            st[i, BEST_D], st[i, BEST_J], st[i, BEST_VX], st[i, BEST_VY] = dist, partner, vx, vy
    st[i, NEAR] = min(st[i, NEAR], dist)


@numba.njit(cache=True, nogil=True, inline="always")
def _pair(st, i, j, gamma_sq):
    """Fold the pair (i, j) into both rows if it is in bound; returns the directed pairs added."""
    dx, dy = st[j, X] - st[i, X], st[j, Y] - st[i, Y]
    if not dx * dx + dy * dy < gamma_sq:
        return 0
    cone = _cone(st, i, j)
    for sgn in (1.0, -1.0):     # (i, j), then (j, i): one call site, _fold is inlined
        _fold(st, i, j, sgn, cone)
        i, j = j, i
    return 2


@numba.njit(cache=True, nogil=True)
def _all_pairs(st, present, gamma, dense_max):
    """Fold every in-bound pair of present vehicles into the state; the directed pair count."""
    idx, win = candidate_windows(st, present, gamma, dense_max)
    gamma_sq = gamma * gamma
    n_pairs = 0
    for a in range(idx.shape[0]):
        for part in range(2):       # one call site: _pair is inlined
            for b in range(win[a, 2 * part], win[a, 2 * part + 1]):
                n_pairs += _pair(st, idx[a], idx[b], gamma_sq)
    return n_pairs


@numba.njit(cache=True, nogil=True)
def _kernel(pos, vel, u_d, active, present, d_veh, gamma, eps, eps_sq,
            u_max, s_max, hover, body, turn_sign, dense_max):
    n = pos.shape[0]
    st = np.zeros((n, N_COLS))
    heading, speed = np.zeros((n, 2)), np.empty(n)
    for i in range(n):
        st[i, X], st[i, Y], st[i, VX], st[i, VY] = pos[i, 0], pos[i, 1], vel[i, 0], vel[i, 1]
        st[i, DSEP] = d_veh[i]
        s = math.sqrt(vel[i, 0] * vel[i, 0] + vel[i, 1] * vel[i, 1])
        speed[i] = s
        if s > EPS:
            heading[i, 0], heading[i, 1] = vel[i, 0] / s, vel[i, 1] / s
        if body and s >= hover:
            st[i, T0], st[i, T1] = heading[i, 0], heading[i, 1]
            st[i, N0], st[i, N1] = heading[i, 1], -heading[i, 0]
        else:
            st[i, T0], st[i, T1], st[i, N0], st[i, N1] = 1.0, 0.0, 0.0, 1.0
        st[i, PP_T] = st[i, PP_N] = st[i, PM_T] = st[i, PM_N] = eps
        st[i, NEAR] = st[i, BEST_D] = np.inf
        st[i, BEST_J] = -1.0
    n_pairs = _all_pairs(st, present, gamma, dense_max)

    u_ne, u_d_box = np.empty((n, 2)), np.empty((n, 2))
    mode = np.zeros(n, np.int8)
    in_bound, collision = np.zeros(n, np.bool_), np.zeros(n, np.bool_)
    conflict = np.zeros(n, np.bool_)           # the flag reported: not colliding
    p_plus, p_minus, nearest = np.empty((n, 2)), np.empty((n, 2)), np.empty(n)
    for i in range(n):
        in_bound[i], collision[i] = st[i, IN_BOUND] > 0, st[i, COLLIDE] > 0
        conflict[i] = st[i, CONFLICT] > 0 and not collision[i]
        p_plus[i, 0], p_plus[i, 1] = st[i, PP_T], st[i, PP_N]
        p_minus[i, 0], p_minus[i, 1] = st[i, PM_T], st[i, PM_N]
        nearest[i] = st[i, NEAR]
        t0, t1, n0, n1 = st[i, T0], st[i, T1], st[i, N0], st[i, N1]
        ud_t = min(max(u_d[i, 0] * t0 + u_d[i, 1] * t1, -u_max), u_max)
        ud_n = min(max(u_d[i, 0] * n0 + u_d[i, 1] * n1, -u_max), u_max)
        v_t = vel[i, 0] * t0 + vel[i, 1] * t1
        v_n = vel[i, 0] * n0 + vel[i, 1] * n1
        u_t, u_n = ud_t, ud_n
        if active[i] and present[i] and st[i, CONFLICT] > 0:   # colliding and closing too
            mode[i] = MODE_MANEUVER
            h0, h1 = heading[i, 0], heading[i, 1]
            if speed[i] < hover:       # hovering rule: turn the nearest conflict's v_i - v_j
                bx, by = st[i, BEST_VX], st[i, BEST_VY]
                norm = math.sqrt(bx * bx + by * by)
                h0, h1 = bx / norm, by / norm
            a0, a1 = u_max * h0, u_max * h1
            m0, m1 = turn_sign * a1, -turn_sign * a0          # u_max L h
            u_t, u_n = m0 * t0 + m1 * t1, m0 * n0 + m1 * n1
        elif active[i] and present[i] and in_bound[i]:
            mode[i] = MODE_MAINTAIN
            u_min = -u_max
            u_t = ((u_min / eps) * p_plus[i, 0] + (u_max / eps) * p_minus[i, 0]
                   + ((ud_t - (u_max + u_min)) / eps_sq) * p_plus[i, 0] * p_minus[i, 0])
            u_n = ((u_min / eps) * p_plus[i, 1] + (u_max / eps) * p_minus[i, 1]
                   + ((ud_n - (u_max + u_min)) / eps_sq) * p_plus[i, 1] * p_minus[i, 1])
        u_t, u_n = _saturate(u_t, u_n, v_t, v_n, u_max, s_max)
        u_ne[i, 0], u_ne[i, 1] = u_t * t0 + u_n * n0, u_t * t1 + u_n * n1
        u_d_box[i, 0], u_d_box[i, 1] = ud_t * t0 + ud_n * n0, ud_t * t1 + ud_n * n1
    return u_ne, mode, in_bound, conflict, collision, p_plus, p_minus, u_d_box, nearest, n_pairs


@numba.njit(cache=True, nogil=True)
def _saturate(u_t, u_n, v_t, v_n, u_max, s_max):
    """drca.saturate for one vehicle."""
    prod_t, prod_n = u_t * v_t, u_n * v_n
    adding = (prod_t if prod_t > 0 else 0.0) + (prod_n if prod_n > 0 else 0.0)
    removing = (prod_t if prod_t < 0 else 0.0) + (prod_n if prod_n < 0 else 0.0)
    if math.sqrt(v_t * v_t + v_n * v_n) >= s_max and adding + removing > 0:
        scale = -removing / adding
        if prod_t > 0:
            u_t = u_t * scale
        if prod_n > 0:
            u_n = u_n * scale
    norm = math.sqrt(u_t * u_t + u_n * u_n)
    if norm > u_max:
        shrink = u_max / norm
        u_t, u_n = u_t * shrink, u_n * shrink
    return u_t, u_n


def _mask(value: np.ndarray | None, n_veh: int, name: str, dtype: type, fill: object) -> np.ndarray:
    if value is None:
        return np.full(n_veh, fill, dtype)
    out = np.ascontiguousarray(value, dtype=dtype)
    if out.shape != (n_veh,):
        raise ValueError(f"{name} must have shape ({n_veh},), got {out.shape}")
    return out


def step(pos_ne_m: np.ndarray, vel_ne_m_s: np.ndarray, u_d_ne_m_s2: np.ndarray,
         params: DrcaParams, *, active: np.ndarray | None = None,
         present: np.ndarray | None = None, d_sep_m: np.ndarray | None = None,
         dense_max_n: int = DENSE_MAX_N) -> drca.DrcaResult:
    """:func:`gcs.core.drca.step`, compiled: same arguments, same result.

    dense_max_n: above this many present vehicles the cell list searches the pairs (tests set
    it to 0 to check the cell list on small fleets).
    """
    missing = unsupported(params)
    if missing:
        raise ValueError(f"the numba DRCA kernel does not implement {', '.join(missing)}")
    pos = np.ascontiguousarray(pos_ne_m, dtype=np.float64)
    vel = np.ascontiguousarray(vel_ne_m_s, dtype=np.float64)
    u_d = np.ascontiguousarray(u_d_ne_m_s2, dtype=np.float64)
    n_veh = pos.shape[0] if pos.ndim == 2 else -1
    if pos.shape != (n_veh, 2) or vel.shape != pos.shape or u_d.shape != pos.shape \
            or not _all_finite(pos, vel, u_d):
        drca._check_inputs(pos, vel, u_d)   # raises the reference's error
    out = _kernel(
        pos, vel, u_d, _mask(active, n_veh, "active", np.bool_, True),
        _mask(present, n_veh, "present", np.bool_, True),
        _mask(d_sep_m, n_veh, "d_sep_m", np.float64, params.d_sep_m),
        float(params.gamma_m), float(params.eps_m_s), float(params.eps_m_s**2),
        float(params.u_max_m_s2), float(params.s_max_m_s), float(params.hover_speed_m_s),
        params.decomposition == "body", 1.0 if params.turn == "left" else -1.0, int(dense_max_n))
    u_ne, mode, in_bound, conflict, collision, p_plus, p_minus, u_d_box, nearest, n_pairs = out
    return drca.DrcaResult(
        u_ne_m_s2=u_ne, mode=mode, in_bound=in_bound, conflict=conflict, collision=collision,
        p_plus=p_plus, p_minus=p_minus, u_d_box_ne_m_s2=u_d_box, nearest_m=nearest,
        n_pairs=int(n_pairs))


def warm_up() -> None:
    """Compile (or load from the cache) the kernel now, so that no control tick pays for it."""
    pos = np.array([[0.0, 0.0], [3.0, 0.5], [50.0, 0.0]])
    step(pos, np.array([[1.0, 0.0], [-1.0, 0.0], [0.0, 0.0]]), np.zeros((3, 2)), DrcaParams(),
         dense_max_n=0)
