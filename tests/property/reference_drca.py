"""A plain per-pair, per-vehicle DRCA written straight from the thesis (oracle for drca.step).

Deliberately scalar Python with math only: no numpy broadcasting, no neighbour grid.
"""

from __future__ import annotations

import math

from gcs.core.params import DrcaParams

EPS = 1e-9


def _rot(vec, ang):
    c, s = math.cos(ang), math.sin(ang)
    return (c * vec[0] - s * vec[1], s * vec[0] + c * vec[1])


def _left(vec, turn):
    out = (vec[1], -vec[0])  # north -> west: counter-clockwise seen from above, in (north, east)
    return out if turn == "left" else (-out[0], -out[1])


def _dot(a, b):
    return a[0] * b[0] + a[1] * b[1]


def reference_step(pos, vel, u_d, params: DrcaParams, active=None):
    """Returns (u, mode) per vehicle; world decomposition; lists of tuples."""
    n = len(pos)
    active = active or [True] * n
    eps, umax = params.eps_m_s, params.u_max_m_s2
    t_ax, n_ax = (1.0, 0.0), (0.0, 1.0)
    u_out, modes = [], []
    for i in range(n):
        ud = [max(-umax, min(umax, _dot(u_d[i], ax))) for ax in (t_ax, n_ax)]
        p_plus, p_minus = [eps, eps], [eps, eps]
        in_bound = conflict = False
        nearest = (math.inf, None)
        for j in range(n):
            if j == i:
                continue
            r = (pos[j][0] - pos[i][0], pos[j][1] - pos[i][1])
            v = (vel[i][0] - vel[j][0], vel[i][1] - vel[j][1])
            dist = math.hypot(*r)
            if dist >= params.gamma_m:
                continue
            in_bound = True
            alpha = math.asin(min(1.0, params.d_sep_m / max(dist, EPS)))
            beta = math.atan2(r[0] * v[1] - r[1] * v[0], _dot(r, v))
            if dist <= EPS:
                beta = 0.0
            if math.hypot(*v) > EPS and abs(beta) < alpha:
                conflict = True
                if dist <= nearest[0]:        # ties: the larger index, as gcs.core.drca
                    nearest = (dist, v)
            c = _rot((r[0] / dist, r[1] / dist), alpha if beta >= 0 else -alpha)
            cv = _dot(c, v)
            e = v if cv <= 0 else (v[0] - cv * c[0], v[1] - cv * c[1])
            e_sq = _dot(e, e)
            r_hat = (r[0] / dist, r[1] / dist)
            if math.hypot(*v) <= EPS:          # at the apex: the cone's axis, cos(alpha)
                inward, limit = r_hat, math.cos(alpha)
            else:                              # on an edge: its inward normal
                k_c = _dot(r_hat, c)
                inward, limit = (r_hat[0] - k_c * c[0], r_hat[1] - k_c * c[1]), 0.0
            for k, ax in enumerate((t_ax, n_ax)):
                if e_sq <= EPS * EPS:
                    along = _dot(inward, ax)
                    if -along > limit:
                        p_plus[k] = 0.0
                    if along > limit:
                        p_minus[k] = 0.0
                    continue
                den = _dot(e, ax)
                if den == 0:
                    continue
                p = e_sq / den
                if p > 0:
                    p_plus[k] = min(p_plus[k], p)
                else:
                    p_minus[k] = min(p_minus[k], -p)
        if not active[i] or not in_bound:
            u, mode = ud, "free"
        elif conflict:
            speed = math.hypot(*vel[i])
            head = vel[i] if speed >= params.hover_speed_m_s else nearest[1]
            norm = math.hypot(*head)
            lv = _left((head[0] / norm, head[1] / norm), params.turn)
            u, mode = [umax * lv[0], umax * lv[1]], "maneuver"
        else:
            u = [(-umax / eps) * p_plus[k] + (umax / eps) * p_minus[k]
                 + (ud[k] / eps**2) * p_plus[k] * p_minus[k] for k in range(2)]
            mode = "maintain"
        u_out.append(tuple(_saturate(u, vel[i], umax, params.s_max_m_s)))
        modes.append(mode)
    return u_out, modes


def _saturate(u, v, umax, smax):
    u = list(u)
    if math.hypot(*v) >= smax:
        adding = sum(u[k] * v[k] for k in range(2) if u[k] * v[k] > 0)
        removing = sum(u[k] * v[k] for k in range(2) if u[k] * v[k] < 0)
        if adding + removing > 0:
            scale = -removing / adding
            u = [u[k] * scale if u[k] * v[k] > 0 else u[k] for k in range(2)]
    norm = math.hypot(*u)
    if norm > umax:
        u = [x * umax / norm for x in u]
    return u
