"""drca_common.dynamics: the optional horizontal jerk limit (realistic sitl-mock flavours)."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from drca_common.dynamics import Command, QuadParams, QuadState, set_armed, step_quad

DT_S = 0.01


def airborne(n: int) -> QuadState:
    s = QuadState.at_rest(np.tile([0.0, 0.0, -2.0], (n, 1)))
    return set_armed(s, np.ones(n, bool))


@settings(max_examples=60, deadline=None)
@given(vel=st.lists(st.floats(-3, 3), min_size=3, max_size=3),
       jerk=st.floats(0.5, 20.0), steps=st.integers(1, 60))
def test_horizontal_acceleration_changes_at_most_jerk_dt_per_step(vel, jerk, steps):
    params = QuadParams(max_jerk_xy_m_s3=jerk)
    state = airborne(1)
    cmd = Command(np.array([vel]))
    for _ in range(steps):
        nxt = step_quad(state, cmd, DT_S, params)
        d = np.linalg.norm(nxt.acc_ned_m_s2[0, :2] - state.acc_ned_m_s2[0, :2])
        assert d <= jerk * DT_S + 1e-9
        state = nxt


@settings(max_examples=30, deadline=None)
@given(vel=st.lists(st.floats(-3, 3), min_size=3, max_size=3))
def test_a_limit_that_never_binds_changes_nothing(vel):
    a, b = airborne(1), airborne(1)
    cmd = Command(np.array([vel]))
    for _ in range(50):
        a = step_quad(a, cmd, DT_S)  # default: no jerk limit
        b = step_quad(b, cmd, DT_S, QuadParams(max_jerk_xy_m_s3=1e9))
    assert np.allclose(a.pos_ned_m, b.pos_ned_m, atol=1e-12)
    assert np.allclose(a.vel_ned_m_s, b.vel_ned_m_s, atol=1e-12)


def test_jerk_limit_softens_the_onset_of_a_step():
    soft, hard = airborne(1), airborne(1)
    cmd = Command(np.array([[1.0, 0.0, 0.0]]))
    for _ in range(10):  # 0.1 s
        soft = step_quad(soft, cmd, DT_S, QuadParams(max_jerk_xy_m_s3=5.0))
        hard = step_quad(hard, cmd, DT_S)
    assert soft.acc_ned_m_s2[0, 0] <= 5.0 * 0.1 + 1e-9 < hard.acc_ned_m_s2[0, 0]
