"""DRCA invariants (Hypothesis): the oracle, symmetries, S, and the thesis's theorems."""

from __future__ import annotations

import numpy as np
from hypothesis import assume, example, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from drca_common.dynamics import PointState, step_double_integrator
from gcs.core import drca
from gcs.core.drca import saturate, step
from gcs.core.params import DrcaParams, theorem1_spacing_m
from tests.property.reference_drca import reference_step

PARAMS = DrcaParams()
coord = st.floats(-8.0, 8.0, allow_nan=False, width=64)
speed = st.floats(-1.5, 1.5, allow_nan=False, width=64)
accel = st.floats(-12.0, 12.0, allow_nan=False, width=64)


@st.composite
def fleets(draw, min_n=2, max_n=8):
    n = draw(st.integers(min_n, max_n))
    pos = draw(arrays(float, (n, 2), elements=coord))
    vel = draw(arrays(float, (n, 2), elements=speed))
    u_d = draw(arrays(float, (n, 2), elements=accel))
    return pos, vel, u_d


def _distinct(pos: np.ndarray) -> bool:
    diff = pos[:, None] - pos[None]
    dist = np.linalg.norm(diff, axis=2) + np.eye(len(pos)) * 1e9
    return bool(dist.min() > 1e-3)


def _near_a_decision_boundary(pos: np.ndarray, vel: np.ndarray, tol: float = 1e-9) -> bool:
    """A pair within rounding of gamma, or of a cone edge (there |e| ~ |v| sin(|beta| - alpha)
    is a difference of nearly equal numbers): two correct implementations may legitimately
    differ there, so the oracle comparison skips it."""
    for i in range(len(pos)):
        for j in range(len(pos)):
            r, v = pos[j] - pos[i], vel[i] - vel[j]
            dist = float(np.hypot(*r))
            if i == j or dist < 1e-3:
                continue
            beta = np.arctan2(r[0] * v[1] - r[1] * v[0], r @ v)
            alpha = np.arcsin(min(1.0, PARAMS.d_sep_m / dist))
            if abs(dist - PARAMS.gamma_m) < tol or abs(abs(beta) - alpha) < 1e-6 \
                    or abs(dist - PARAMS.d_sep_m) < tol:
                return True
            if np.hypot(*v) < 1e-9 and np.any(np.abs(np.abs(r / dist) - np.cos(alpha)) < 1e-9):
                return True          # at rest, an axis exactly on the cone's edge
    return False


def _distinct_distances(pos: np.ndarray) -> bool:
    """No two pairs equally far apart: the hovering rule's nearest conflict is then unique
    (exact ties are broken by vehicle index, which a permutation changes)."""
    i, j = np.triu_indices(len(pos), 1)
    dist = np.sort(np.linalg.norm(pos[i] - pos[j], axis=1))
    return _distinct(pos) and bool(np.all(np.diff(dist) > 1e-6))


@settings(max_examples=300, deadline=None)
@given(fleets())
@example((np.array([[0, -2], [-2, 1.5], [-2, 3], [-2, 0], [2, -2], [-2, -2], [0, 0]], float),
          np.array([[-1, 0], [0, 0], [0, 0], [0, -1], [0, 0], [0, 0], [0, 0]], float),
          np.zeros((7, 2))))   # vehicle 6 hovers with two conflicts equally near: the larger wins
def test_vectorized_matches_per_pair_reference(fleet):
    pos, vel, u_d = fleet
    assume(_distinct(pos) and not _near_a_decision_boundary(pos, vel))
    res = step(pos, vel, u_d, PARAMS)
    ref_u, ref_mode = reference_step(pos.tolist(), vel.tolist(), u_d.tolist(), PARAMS)
    np.testing.assert_allclose(res.u_ne_m_s2, np.array(ref_u), atol=1e-7)
    assert [drca.MODE_NAMES[m] for m in res.mode] == ref_mode


@settings(max_examples=200, deadline=None)
@given(fleets(), st.randoms(use_true_random=False))
def test_permuting_vehicles_permutes_outputs(fleet, rnd):
    pos, vel, u_d = fleet
    if not _distinct_distances(pos):
        return
    perm = np.array(rnd.sample(range(len(pos)), len(pos)))
    a = step(pos, vel, u_d, PARAMS)
    b = step(pos[perm], vel[perm], u_d[perm], PARAMS)
    np.testing.assert_allclose(b.u_ne_m_s2, a.u_ne_m_s2[perm], atol=1e-9)
    np.testing.assert_array_equal(b.mode, a.mode[perm])


@settings(max_examples=200, deadline=None)
@given(fleets(), st.integers(-32000, 32000), st.integers(-32000, 32000))
def test_translating_everything_changes_nothing(fleet, dn, de):
    # Positions and shifts on a 1/64 m grid, so that relative positions are bit-exact and
    # only the algorithm (not rounding at a decision boundary) can make a difference.
    pos, vel, u_d = fleet
    pos = np.round(pos * 64) / 64
    dn, de = dn / 64, de / 64
    a = step(pos, vel, u_d, PARAMS)
    b = step(pos + np.array([dn, de]), vel, u_d, PARAMS)
    np.testing.assert_allclose(b.u_ne_m_s2, a.u_ne_m_s2, atol=1e-6)
    np.testing.assert_array_equal(b.mode, a.mode)


@settings(max_examples=300, deadline=None)
@given(fleets(min_n=1, max_n=12))
def test_outputs_finite_and_in_constraint_set(fleet):
    pos, vel, u_d = fleet
    res = step(pos, vel, u_d, PARAMS)
    assert np.all(np.isfinite(res.u_ne_m_s2))
    assert np.all(np.linalg.norm(res.u_ne_m_s2, axis=1) <= PARAMS.u_max_m_s2 + 1e-9)
    fast = np.linalg.norm(vel, axis=1) >= PARAMS.s_max_m_s
    assert np.all((res.u_ne_m_s2 * vel).sum(1)[fast] <= 1e-9)
    assert np.all((res.p_plus > 0) | (res.p_plus == 0)) and np.all(res.p_plus <= PARAMS.eps_m_s)


@settings(max_examples=100, deadline=None)
@given(arrays(float, (1, 2), elements=speed), arrays(float, (1, 2), elements=accel))
def test_isolated_vehicle_keeps_its_desired_control(vel, u_d):
    res = step(np.zeros((1, 2)), vel, u_d, PARAMS)
    expected = saturate(np.clip(u_d, -PARAMS.u_max_m_s2, PARAMS.u_max_m_s2), vel,
                        PARAMS.u_max_m_s2, PARAMS.s_max_m_s)
    np.testing.assert_allclose(res.u_ne_m_s2, expected)
    assert res.mode[0] == drca.MODE_FREE


vec = arrays(float, (1, 2), elements=st.floats(-20, 20, allow_nan=False, width=64))


@settings(max_examples=500, deadline=None)
@given(vec, vec)
def test_saturation_keeps_every_sign_and_lands_in_c(u, v):
    out = saturate(u, v, PARAMS.u_max_m_s2, PARAMS.s_max_m_s)
    assert np.all((np.sign(out) == np.sign(u)) | (out == 0))
    assert np.linalg.norm(out) <= PARAMS.u_max_m_s2 + 1e-9
    if np.linalg.norm(v) >= PARAMS.s_max_m_s:
        assert float((out * v).sum()) <= 1e-9
    if np.linalg.norm(u) <= PARAMS.u_max_m_s2 and (
            np.linalg.norm(v) < PARAMS.s_max_m_s or float((u * v).sum()) <= 0):
        np.testing.assert_allclose(out, u)  # already in C: unchanged


def _conflict_free(pos: np.ndarray, vel: np.ndarray, d_sep: float) -> bool:
    for i in range(len(pos)):
        for j in range(len(pos)):
            if i == j:
                continue
            r, v = pos[j] - pos[i], vel[i] - vel[j]
            dist = np.linalg.norm(r)
            if dist <= d_sep * 1.05:
                return False
            if np.linalg.norm(v) < 1e-6:
                continue
            beta = np.arctan2(r[0] * v[1] - r[1] * v[0], r @ v)
            if abs(beta) < np.arcsin(d_sep / dist) + 0.02:
                return False
    return True


@settings(max_examples=25, deadline=None)
@given(st.integers(2, 8), st.integers(0, 2**32 - 1))
def test_theorem2_conflict_free_start_never_collides(n, seed):
    """Thesis Theorem 2: double integrator, inputs in C, small step, conflict-free start."""
    rng = np.random.default_rng(seed)
    params = DrcaParams(gamma_m=1e3)   # every pair is considered, as in the theorem
    for _ in range(200):
        pos = rng.uniform(-4, 4, (n, 2))
        vel = rng.uniform(-1, 1, (n, 2))
        if _conflict_free(pos, vel, params.d_sep_m):
            break
    else:
        return
    goal = -pos  # desired controls push everyone through the middle
    state = PointState(pos, vel)
    dt_s, min_sep = 0.002, np.inf
    for _ in range(3000):
        u_d = 2.0 * (goal - state.pos_m) - 2.0 * state.vel_m_s
        res = step(state.pos_m, state.vel_m_s, u_d, params)
        state = step_double_integrator(state, res.u_ne_m_s2, dt_s)
        diff = state.pos_m[:, None] - state.pos_m[None]
        dist = np.linalg.norm(diff, axis=2) + np.eye(n) * 1e9
        min_sep = min(min_sep, dist.min())
    assert min_sep >= params.d_sep_m - 1e-3, f"collision: min separation {min_sep:.4f} m"


@settings(max_examples=30, deadline=None)
@given(st.integers(2, 6), st.integers(0, 2**32 - 1), st.floats(0.3, 1.25))
def test_theorem1_loiter_spacing_never_collides(n, seed, speed_m_s):
    """Thesis Theorem 1: all loitering at max turn rate, spaced 4 s/u + d apart."""
    rng = np.random.default_rng(seed)
    spacing = theorem1_spacing_m(speed_m_s, PARAMS.u_max_m_s2, PARAMS.d_sep_m)
    pos = np.array([[k * spacing * 1.001, rng.uniform(-0.01, 0.01)] for k in range(n)])
    heading = rng.uniform(-np.pi, np.pi, n)
    state = PointState(pos, speed_m_s * np.stack([np.cos(heading), np.sin(heading)], 1))
    min_sep = np.inf
    # Holding u for a step adds (u dt)^2 to |v|^2: the speed creeps up by 2 pi u dt / s per loop,
    # the radius twice that. dt = 0.2 ms keeps that under 5 mm; the assertion allows 5 mm.
    dt_s = 0.0002
    for _ in range(int(2 * np.pi * speed_m_s / PARAMS.u_max_m_s2 / dt_s) + 50):
        unit = state.vel_m_s / np.linalg.norm(state.vel_m_s, axis=1, keepdims=True)
        state = step_double_integrator(state, drca.turn_accel_ne(unit, PARAMS), dt_s)
        diff = state.pos_m[:, None] - state.pos_m[None]
        min_sep = min(min_sep, (np.linalg.norm(diff, axis=2) + np.eye(n) * 1e9).min())
    assert min_sep >= PARAMS.d_sep_m - 5e-3
