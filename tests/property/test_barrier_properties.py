"""The barrier maneuver's certificate (docs/drca.md), tested as invariants with Hypothesis.

On the ideal double integrator at the 50 Hz tick: if every pair's look-ahead segments are at
least D = d_sep + margin apart, then after every filtered tick they still are (cooperative pairs
and static non-cooperative vehicles alike), speeds stay <= s_max, |u| <= u_max, and no tick is
infeasible. The lemma behind it: braking satisfies every constraint the filter builds. With
barrier_approach_s (the exponential barrier, gcs.settings.DAEMON_DRCA) all of that holds too,
and an in-bound pair's gap excess over D (up to the approach band) shrinks by at most the
approach share per tick.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from drca_common.dynamics import PointState, step_double_integrator
from gcs.core import barrier, drca
from gcs.core.neighbors import pairs_within
from gcs.core.params import DrcaParams

PARAMS = DrcaParams(maneuver="barrier")
#: The same with the exponential barrier at a velocity loop's time constant (1 s: share 0.02).
APPROACH = DrcaParams(maneuver="barrier", barrier_approach_s=1.0)
BOTH = pytest.mark.parametrize("params", [PARAMS, APPROACH], ids=["one_tick", "approach_1s"])
T_S = barrier.horizon_s(PARAMS)
D_M = barrier.separation_m(PARAMS)
TOL_M = 1e-7
assert barrier.horizon_s(APPROACH) == T_S and barrier.separation_m(APPROACH) == D_M


def _all_pairs(n: int) -> tuple[np.ndarray, np.ndarray]:
    i, j = np.triu_indices(n, 1)
    return i, j


def _min_gap(pos: np.ndarray, vel: np.ndarray) -> float:
    i, j = _all_pairs(len(pos))
    return float(barrier.segment_gaps_m(pos, vel, i, j, T_S).min())


@st.composite
def safe_fleets(draw, max_n=10):
    """Positions in a small square, velocities <= s_max, every pair's segments >= D apart."""
    n = draw(st.integers(2, max_n))
    side = 2.0 + 1.6 * np.sqrt(n)
    pos = draw(arrays(float, (n, 2), elements=st.floats(-side / 2, side / 2, width=64)))
    heading = draw(arrays(float, (n,), elements=st.floats(0.0, 2 * np.pi, width=64)))
    speed = draw(arrays(float, (n,), elements=st.floats(0.0, PARAMS.s_max_m_s, width=64)))
    vel = speed[:, None] * np.stack([np.cos(heading), np.sin(heading)], axis=1)
    n_obst = draw(st.integers(0, min(2, n - 1)))
    vel[:n_obst] = 0.0                             # the first n_obst are static obstacles
    keep = _greedy_safe(pos, vel)
    assume(len(keep) >= 2)
    goal = draw(arrays(float, (n, 2), elements=st.floats(-side, side, width=64)))
    return pos[keep], vel[keep], goal[keep], int((keep < n_obst).sum())


def _greedy_safe(pos: np.ndarray, vel: np.ndarray) -> np.ndarray:
    """Indices of vehicles kept in order while their segments stay >= D from those kept."""
    kept: list[int] = []
    for k in range(len(pos)):
        if kept:
            idx = np.array(kept)
            gaps = barrier.segment_gaps_m(pos, vel, np.full(len(idx), k), idx, T_S)
            if gaps.min() < D_M:
                continue
        kept.append(k)
    return np.array(kept)


def _u_desired(pos: np.ndarray, vel: np.ndarray, goal: np.ndarray) -> tuple[np.ndarray, ...]:
    to_goal = goal - pos
    dist = np.linalg.norm(to_goal, axis=1, keepdims=True)
    v_d = to_goal / np.maximum(dist, 1e-9) * np.minimum(1.0, dist)
    return v_d, (v_d - vel) / PARAMS.accel_tau_s


def _constraints(params: DrcaParams, pos: np.ndarray, vel: np.ndarray, active: np.ndarray,
                 prune: bool = True) -> tuple[np.ndarray, ...]:
    i_idx, j_idx = pairs_within(pos, params.gamma_m)
    return barrier._pair_constraints(
        pos, vel, i_idx, j_idx, active, params.tick_s, T_S, D_M,
        barrier.prune_margin_m(vel, params) if prune else None, params.barrier_margin_m,
        share=barrier.approach_share(params), band_m=barrier.approach_band_m(params))


@BOTH
@settings(max_examples=100, deadline=None)
@given(fleet=safe_fleets())
def test_braking_satisfies_every_constraint(params, fleet):
    """The lemma: from any state meeting the invariant, braking is feasible for the filter."""
    pos, vel, _, _ = fleet
    nrm, beta, own, _, _ = _constraints(params, pos, vel, np.ones(len(pos), bool))
    brake = barrier.brake_accel(vel, params.brake_m_s2, params.tick_s)
    assert np.all((nrm * brake[own]).sum(1) >= beta - 1e-6)
    s_nrm, s_beta = barrier._speed_constraint(vel, params)
    assert np.all((s_nrm * brake).sum(1) >= s_beta - 1e-6)


@BOTH
@settings(max_examples=25, deadline=None)
@given(fleet=safe_fleets())
def test_invariant_holds_after_every_filtered_tick(params, fleet):
    """Segments >= D apart, |v| <= s_max, |u| <= u_max, never infeasible, for 100 ticks; an
    in-bound pair keeps at least (1 - share) of its gap excess over D (up to the band) a tick."""
    pos, vel, goal, n_obst = fleet
    n = len(pos)
    active = np.ones(n, bool)
    active[:n_obst] = False                      # non-cooperative, hovering: static
    state = PointState(pos.copy(), vel.copy())
    keep, band_m = 1.0 - barrier.approach_share(params), barrier.approach_band_m(params)
    i_all, j_all = _all_pairs(n)
    for _ in range(100):
        v_d, u_d = _u_desired(state.pos_m, state.vel_m_s, goal)
        v_d[~active] = 0.0
        u_d[~active] = 0.0
        res = drca.step(state.pos_m, state.vel_m_s, u_d, params, active=active,
                        vel_des_ne_m_s=v_d, gain_s=params.accel_tau_s)
        assert res.infeasible is not None and not res.infeasible.any()
        u = res.u_ne_m_s2
        assert np.all(np.linalg.norm(u, axis=1) <= params.u_max_m_s2 + 1e-9)
        gap_m = barrier.segment_gaps_m(state.pos_m, state.vel_m_s, i_all, j_all, T_S)
        near = np.linalg.norm(state.pos_m[i_all] - state.pos_m[j_all], axis=1) < params.gamma_m
        state = step_double_integrator(state, u, params.tick_s)
        gap_next_m = barrier.segment_gaps_m(state.pos_m, state.vel_m_s, i_all, j_all, T_S)
        assert gap_next_m.min() >= D_M - TOL_M
        excess_m = np.minimum(gap_m[near] - D_M, band_m)
        assert np.all(gap_next_m[near] - D_M >= keep * excess_m - TOL_M)
        assert np.all(np.linalg.norm(state.vel_m_s, axis=1) <= params.s_max_m_s + 1e-9)
        assert np.all(state.vel_m_s[~active] == 0.0)


@settings(max_examples=100, deadline=None)
@given(arrays(float, (6, 2), elements=st.floats(-3, 3, width=64)),
       arrays(float, (6, 2), elements=st.floats(-3, 3, width=64)))
def test_segment_closest_points_match_a_dense_search(ends_a, ends_b):
    """Closest points of two segments: no pair of sampled points is closer (to rounding)."""
    p1, d1 = ends_a[:3], ends_a[3:] - ends_a[:3]
    p2, d2 = ends_b[:3], ends_b[3:] - ends_b[:3]
    c1, c2 = barrier.segment_closest(p1, d1, p2, d2)
    got = np.linalg.norm(c1 - c2, axis=1)
    s = np.linspace(0.0, 1.0, 101)
    a = p1[:, None, :] + s[None, :, None] * d1[:, None, :]
    b = p2[:, None, :] + s[None, :, None] * d2[:, None, :]
    brute = np.linalg.norm(a[:, :, None] - b[:, None, :], axis=3).min(axis=(1, 2))
    assert np.all(got <= brute + 1e-9)
    assert np.all(got >= brute - 0.006 * (np.linalg.norm(d1, axis=1) + np.linalg.norm(d2, axis=1))
                  - 1e-9)


@BOTH
@settings(max_examples=100, deadline=None)
@given(fleet=safe_fleets())
def test_pruned_pairs_could_never_bind(params, fleet):
    """Every half-plane the pruning leaves out has beta <= -u_max: no |u| <= u_max breaks it."""
    pos, vel, _, _ = fleet
    active = np.ones(len(pos), bool)
    full = _constraints(params, pos, vel, active, prune=False)
    kept = _constraints(params, pos, vel, active)
    kept_pairs = set(zip(kept[2].tolist(), kept[3].tolist(), strict=True))
    dropped = np.array([(o, t) not in kept_pairs for o, t in
                        zip(full[2].tolist(), full[3].tolist(), strict=True)], bool)
    assert np.all(full[1][dropped] <= -params.u_max_m_s2)


def test_a_pair_keeps_the_mean_of_its_per_vehicle_separations():
    """A stale vehicle's separation is grown (gcs.core.fleet_state; a remote one's by its age):
    the filter keeps that pair's D, not params.d_sep_m's. A wants to fly north into B, 2 m
    away; with both at d_sep 1 m it may, with B's grown to 3 m (pair D 2.2 m) it may not."""
    pos = np.array([[0.0, 0.0], [2.0, 0.0]])
    vel = np.zeros((2, 2))
    v_d = np.array([[1.0, 0.0], [0.0, 0.0]])
    u_d = (v_d - vel) / PARAMS.vel_tau_s
    north = {}
    for d_sep in ((1.0, 1.0), (1.0, 3.0)):
        res = drca.step(pos, vel, u_d, PARAMS, d_sep_m=np.array(d_sep), vel_des_ne_m_s=v_d)
        north[d_sep[1]] = float(res.u_ne_m_s2[0, 0])
    assert north[1.0] > 0.5 and north[3.0] <= 0.0, north


def _solve_exhaustive(u0: np.ndarray, cn: np.ndarray, cb: np.ndarray) -> tuple[np.ndarray, ...]:
    """The reference 2-D QP: every candidate (u0, each projection, each pairwise corner), the
    nearest feasible one. (V, 2) u0, (V, K, 2) cn, (V, K) cb."""
    k = cb.shape[1]
    viol = np.maximum(cb - (cn * u0[:, None, :]).sum(2), 0.0)
    cand = [u0[:, None, :], u0[:, None, :] + viol[:, :, None] * cn]
    ia, ib = np.triu_indices(k, 1)
    na, nb = cn[:, ia], cn[:, ib]
    det = na[..., 0] * nb[..., 1] - na[..., 1] * nb[..., 0]
    sdet = np.where(np.abs(det) > 1e-9, det, np.nan)
    cx = (cb[:, ia] * nb[..., 1] - cb[:, ib] * na[..., 1]) / sdet
    cy = (na[..., 0] * cb[:, ib] - nb[..., 0] * cb[:, ia]) / sdet
    cand.append(np.stack([cx, cy], axis=2))
    c = np.concatenate(cand, axis=1)
    lhs = np.einsum("vck,vjk->vcj", c, cn)
    feasible = np.all(lhs >= cb[:, None, :] - barrier.TOL_M_S2, axis=2)
    cost = np.where(feasible, ((c - u0[:, None, :]) ** 2).sum(2), np.inf)
    return np.nanmin(np.where(np.isnan(cost), np.inf, cost), axis=1)


@settings(max_examples=300, deadline=None)
@given(st.integers(1, 6), st.integers(0, 10), st.integers(0, 2**32 - 1))
def test_the_filter_solve_finds_the_exhaustive_optimum(n_rows, k_pair, seed):
    """_solve (projections first, then only the corners of a line u0 breaks) against every
    candidate: the same feasibility verdict, and its answer feasible and as near to u0."""
    rng = np.random.default_rng(seed)
    n = n_rows + 1
    rows = np.arange(n_rows)
    own = np.repeat(rows, rng.integers(0, k_pair + 1, n_rows))
    ang = rng.uniform(0, 2 * np.pi, own.size)
    nrm = np.stack([np.cos(ang), np.sin(ang)], axis=1)
    beta = rng.uniform(-4.0, 4.0, own.size)
    u_nom = rng.uniform(-6.0, 6.0, (n, 2))
    s_ang = rng.uniform(0, 2 * np.pi, n)
    s_nrm = np.stack([np.cos(s_ang), np.sin(s_ang)], axis=1)
    s_beta = rng.uniform(-6.0, 1.0, n)
    u_a = PARAMS.u_max_m_s2
    u, ok = barrier._solve(rows, u_nom, own, nrm, beta, s_nrm, s_beta, u_a)
    # the same half-planes, in the reference's layout
    lines = [[(nrm[m], beta[m]) for m in np.flatnonzero(own == r)]
             + [(s_nrm[r], s_beta[r])]
             + [(-o, -u_a * np.cos(np.pi / 8)) for o in barrier._OCT] for r in rows]
    k = max(len(x) for x in lines)
    cn, cb = np.zeros((n_rows, k, 2)), np.full((n_rows, k), -1.0)
    for r, x in enumerate(lines):
        cn[r, :len(x)] = [a for a, _ in x]
        cb[r, :len(x)] = [b for _, b in x]
    ref_cost = _solve_exhaustive(u_nom[rows], cn, cb)
    assert np.array_equal(ok, np.isfinite(ref_cost))
    got = u[ok]
    assert np.all(np.einsum("vk,vjk->vj", got, cn[ok]) >= cb[ok] - 1e-6)
    cost = ((got - u_nom[rows][ok]) ** 2).sum(1)
    assert np.all(cost <= ref_cost[ok] + 1e-6)
