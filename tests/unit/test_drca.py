"""DRCA core: hand-checked geometry, the NED left turn, F, S, and the hovering rule."""

from __future__ import annotations

import numpy as np
import pytest

from gcs.core import drca
from gcs.core.drca import MODE_FREE, MODE_MAINTAIN, MODE_MANEUVER, control_function, saturate
from gcs.core.params import DrcaParams

P = DrcaParams()
Z2 = np.zeros((2, 2))


def test_left_turn_in_ned_turns_north_to_west_and_east_to_north():
    left = drca.turn_matrix("left")
    np.testing.assert_allclose(left @ [1.0, 0.0], [0.0, -1.0])  # north -> west
    np.testing.assert_allclose(left @ [0.0, 1.0], [1.0, 0.0])   # east -> north
    np.testing.assert_allclose(drca.turn_matrix("right") @ [1.0, 0.0], [0.0, 1.0])


def test_head_on_in_bound_both_maneuver_to_their_own_left():
    pos = np.array([[-2.5, 0.0], [2.5, 0.0]])
    vel = np.array([[1.0, 0.0], [-1.0, 0.0]])
    res = drca.step(pos, vel, Z2, P)
    assert list(res.mode) == [MODE_MANEUVER, MODE_MANEUVER]
    assert res.conflict.all() and res.in_bound.all()
    # Vehicle 0 flies north: its left is west (east < 0). Vehicle 1 flies south: left is east.
    np.testing.assert_allclose(res.u_ne_m_s2, [[0, -P.u_max_m_s2], [0, P.u_max_m_s2]])


def test_turn_right_parameter_flips_the_maneuver():
    pos = np.array([[-2.5, 0.0], [2.5, 0.0]])
    vel = np.array([[1.0, 0.0], [-1.0, 0.0]])
    res = drca.step(pos, vel, Z2, DrcaParams(turn="right"))
    np.testing.assert_allclose(res.u_ne_m_s2, [[0, P.u_max_m_s2], [0, -P.u_max_m_s2]])


def test_out_of_bound_conflict_is_ignored():
    pos = np.array([[-3.5, 0.0], [3.5, 0.0]])
    vel = np.array([[1.0, 0.0], [-1.0, 0.0]])
    u_d = np.array([[0.3, 0.1], [-0.2, 0.0]])
    res = drca.step(pos, vel, u_d, P)
    assert list(res.mode) == [MODE_FREE, MODE_FREE]
    np.testing.assert_allclose(res.u_ne_m_s2, u_d)


def test_hovering_vehicle_in_conflict_steps_aside_to_the_left_of_relative_velocity():
    pos = np.array([[0.0, 0.0], [2.5, 0.0]])      # vehicle 1 comes south at the hoverer
    vel = np.array([[0.0, 0.0], [-1.0, 0.0]])
    res = drca.step(pos, vel, Z2, P)
    # relative velocity of the hoverer is north; its left is west; the mover's left is east.
    np.testing.assert_allclose(res.u_ne_m_s2, [[0, -P.u_max_m_s2], [0, P.u_max_m_s2]])


def test_inactive_vehicle_passes_desired_control_but_stays_an_obstacle():
    pos = np.array([[0.0, 0.0], [2.5, 0.0]])
    vel = np.array([[0.0, 0.0], [-1.0, 0.0]])
    u_d = np.array([[0.5, 0.0], [0.0, 0.0]])
    res = drca.step(pos, vel, u_d, P, active=np.array([False, True]))
    np.testing.assert_allclose(res.u_ne_m_s2[0], [0.5, 0.0])
    assert res.mode[0] == MODE_FREE and res.mode[1] == MODE_MANEUVER


def test_absent_vehicle_is_no_obstacle():
    pos = np.array([[0.0, 0.0], [2.5, 0.0]])
    vel = np.array([[0.0, 0.0], [-1.0, 0.0]])
    res = drca.step(pos, vel, Z2, P, present=np.array([False, True]))
    assert list(res.mode) == [MODE_FREE, MODE_FREE]


def test_maintenance_pushes_away_from_the_near_cone():
    # Passing 3 m to the east of each other: in bound, not in conflict.
    pos = np.array([[-2.5, 0.0], [2.5, 3.0]])
    vel = np.array([[1.0, 0.0], [-1.0, 0.0]])
    res = drca.step(pos, vel, Z2, P)
    assert list(res.mode) == [MODE_MAINTAIN, MODE_MAINTAIN]
    assert res.u_ne_m_s2[0, 1] < 0 < res.u_ne_m_s2[1, 1]   # each away from the other
    assert np.all(res.p_plus <= P.eps_m_s) and np.all(res.p_minus > 0)


def test_per_pair_d_sep_uses_the_mean_of_the_two():
    pos = np.array([[0.0, 0.0], [1.2, 0.0]])
    vel = np.zeros((2, 2))
    assert not drca.step(pos, vel, Z2, P).collision.any()
    res = drca.step(pos, vel, Z2, P, d_sep_m=np.array([1.0, 2.0]))
    assert res.collision.all()


@pytest.mark.parametrize(("p_plus", "p_minus", "expected"), [
    (1.0, 1.0, 0.7),     # both far: u_d
    (0.0, 0.0, 0.0),     # squeezed from both sides: stop
    (1.0, 0.0, -P.u_max_m_s2),
    (0.0, 1.0, P.u_max_m_s2),
])
def test_control_function_corners(p_plus, p_minus, expected):
    out = control_function(np.array(p_plus), np.array(p_minus), np.array(0.7),
                           P.u_max_m_s2, P.eps_m_s)
    assert float(out) == pytest.approx(expected)


def test_saturation_does_not_flip_a_sign_where_projection_would():
    v = np.array([[1.5, 0.3]])          # faster than s_max
    u = np.array([[0.2, 1.0]])          # both components add speed
    proj = u - v * (u @ v.T) / (v @ v.T)
    assert proj[0, 0] < 0 < u[0, 0]     # the plain projection flips the north component
    out = saturate(u, v, P.u_max_m_s2, P.s_max_m_s)
    np.testing.assert_allclose(out, [[0.0, 0.0]])
    mixed = saturate(np.array([[1.0, -1.0]]), np.array([[1.5, 0.5]]), P.u_max_m_s2, P.s_max_m_s)
    assert mixed[0, 1] == -1.0 and 0 <= mixed[0, 0] < 1.0          # only the adder shrinks
    assert float((mixed @ np.array([1.5, 0.5]))[0]) == pytest.approx(0.0, abs=1e-12)


def test_bad_shapes_and_nan_are_rejected_with_the_name():
    with pytest.raises(ValueError, match=r"pos_ne_m must have shape \(N, 2\), got \(2, 3\)"):
        drca.step(np.zeros((2, 3)), np.zeros((2, 3)), np.zeros((2, 3)), P)
    with pytest.raises(ValueError, match="vel_ne_m_s must be finite"):
        drca.step(np.zeros((1, 2)), np.full((1, 2), np.nan), np.zeros((1, 2)), P)


def test_body_decomposition_uses_velocity_axes():
    params = DrcaParams(decomposition="body")
    t_ax, n_ax = drca.axes(np.array([[0.0, 1.0], [0.0, 0.0]]), params)
    np.testing.assert_allclose(t_ax, [[0, 1], [1, 0]])        # moving east; hoverer: world
    np.testing.assert_allclose(n_ax, [[1, 0], [0, 1]])        # left of east is north


def test_pair_at_rest_blocks_only_the_half_axes_into_its_cone():
    # Vehicle 1 due north of vehicle 0, both at rest: 0 must not accelerate north, may go east.
    pos = np.array([[0.0, 0.0], [3.0, 0.0]])
    u_d = np.array([[2.0, 1.5], [0.0, -1.0]])
    res = drca.step(pos, np.zeros((2, 2)), u_d, P)
    assert list(res.mode) == [MODE_MAINTAIN, MODE_MAINTAIN]
    assert res.p_minus[0, 0] == 0.0 and res.p_plus[0, 0] == P.eps_m_s      # north blocked
    assert res.p_plus[0, 1] == res.p_minus[0, 1] == P.eps_m_s            # east/west free
    assert res.u_ne_m_s2[0, 0] < 0 < res.u_ne_m_s2[0, 1]                 # pushed away, goes east
    expected = np.array([P.u_max_m_s2, -1.0])                            # 1: away north, west,
    np.testing.assert_allclose(res.u_ne_m_s2[1], expected * P.u_max_m_s2 / np.linalg.norm(
        expected))                                                       # scaled into |u|<=u_max


def test_pair_at_rest_off_axis_is_free_to_follow_its_desired_control():
    # The other vehicle 3 m to the north-east: no axis direction enters its 19.5 deg cone.
    pos = np.array([[0.0, 0.0], [2.12, 2.12]])
    u_d = np.array([[-1.0, 0.5], [0.5, 0.5]])
    res = drca.step(pos, np.zeros((2, 2)), u_d, P)
    np.testing.assert_allclose(res.u_ne_m_s2, u_d)


def test_vehicles_at_rest_within_gamma_do_not_deadlock():
    """Two hovering vehicles 4 m apart set off and pass each other.

    They cannot then stop at their goals while still within gamma of each other (thesis 6.4:
    the maintenance equilibrium keeps the relative velocity inside the buffer), so only the
    passing is asserted.
    """
    from drca_common.dynamics import PointState, step_double_integrator

    goal = np.array([[4.0, 0.3], [0.0, 0.0]])
    state = PointState(np.array([[0.0, 0.0], [4.0, 0.3]]), np.zeros((2, 2)))
    min_sep = np.inf
    for _ in range(1500):
        u_d = 1.5 * (goal - state.pos_m) - 2.0 * state.vel_m_s
        res = drca.step(state.pos_m, state.vel_m_s, u_d, P)
        state = step_double_integrator(state, res.u_ne_m_s2, 0.02)
        min_sep = min(min_sep, float(np.linalg.norm(state.pos_m[0] - state.pos_m[1])))
    assert state.pos_m[0, 0] > 3.5 and state.pos_m[1, 0] < 0.5      # north positions traded
    assert min_sep >= P.d_sep_m


# ---- the barrier maneuver (gcs/core/barrier.py, docs/drca.md "The barrier maneuver") ----

BAR = DrcaParams(maneuver="barrier")


def test_barrier_leaves_vehicles_hovering_1_5_d_sep_apart_alone():
    """No maintenance push: at rest inside each other's gamma, u = u_d (here 0)."""
    pos = np.array([[0.0, 0.0], [1.5, 0.0]])
    res = drca.step(pos, Z2, Z2, BAR)
    assert res.in_bound.all()
    np.testing.assert_array_equal(res.u_ne_m_s2, Z2)
    assert list(res.mode) == [MODE_MAINTAIN, MODE_MAINTAIN]
    # all_turn_left pushes them apart (the thesis's limit)
    assert np.abs(drca.step(pos, Z2, Z2, P).u_ne_m_s2).max() > 1.0


def test_barrier_brakes_a_closing_pair_and_shares_the_work():
    """Head-on at 1.25 m/s, look-ahead segments 0.02 m beyond D apart: both decelerate by the
    same amount, feasibly."""
    from gcs.core import barrier

    gap0 = barrier.separation_m(BAR) + 0.02
    pos = np.array([[0.0, 0.0], [gap0 + 2 * 1.25 * barrier.horizon_s(BAR), 0.0]])
    vel = np.array([[1.25, 0.0], [-1.25, 0.0]])
    res = drca.step(pos, vel, Z2, BAR, vel_des_ne_m_s=Z2)   # no liveness bias: the filter alone
    assert res.infeasible is not None and not res.infeasible.any()
    assert list(res.mode) == [MODE_MANEUVER, MODE_MANEUVER]
    u = res.u_ne_m_s2
    assert u[0, 0] < -1.0 and u[1, 0] > 1.0
    assert u[0, 0] == pytest.approx(-u[1, 0], rel=1e-6)
    assert np.linalg.norm(u, axis=1).max() <= BAR.u_max_m_s2 + 1e-9


def test_barrier_non_cooperative_obstacle_leaves_all_the_work_to_the_other():
    """The obstacle gets u_d (0); the other alone keeps the segments D apart."""
    from gcs.core import barrier

    t_look, d_keep = barrier.horizon_s(BAR), barrier.separation_m(BAR)
    pos = np.array([[0.0, 0.0], [d_keep + 0.01 + t_look, 0.0]])
    vel = np.array([[1.0, 0.0], [0.0, 0.0]])
    u = drca.step(pos, vel, Z2, BAR, active=np.array([True, False]),
                  vel_des_ne_m_s=Z2).u_ne_m_s2
    assert u[1, 0] == 0.0 and u[0, 0] < -0.5
    pos1 = pos + vel * BAR.tick_s + 0.5 * u * BAR.tick_s**2
    vel1 = vel + u * BAR.tick_s
    gap = barrier.segment_gaps_m(pos1, vel1, np.array([0]), np.array([1]), t_look)
    assert gap[0] >= d_keep - 1e-9


def test_barrier_speed_never_exceeds_s_max_on_the_double_integrator():
    """At s_max with u_d pushing forward and sideways, |v + u tick| <= s_max."""
    vel = np.array([[BAR.s_max_m_s, 0.0]])
    for u_d in ([8.0, 0.0], [0.0, 8.0], [5.0, 5.0]):
        u = drca.step(np.zeros((1, 2)), vel, np.array([u_d]), BAR).u_ne_m_s2
        assert np.linalg.norm(vel + u * BAR.tick_s) <= BAR.s_max_m_s + 1e-12


def test_barrier_velocity_path_sends_v_plus_u_tau():
    from gcs.core.command import run_path, velocity_gain_s

    assert velocity_gain_s(BAR) == BAR.vel_tau_s and velocity_gain_s(P) == P.dt_gain_s
    pos = np.array([[0.0, 0.0, -1.0], [2.0, 0.0, -1.0]])
    vel = np.array([[1.25, 0.0, 0.0], [-1.25, 0.0, 0.0]])
    out = run_path("velocity", pos, vel, vel.copy(), BAR)
    np.testing.assert_allclose(out.setpoint_vel_ned_m_s[:, :2],
                               vel[:, :2] + out.drca.u_ne_m_s2 * BAR.vel_tau_s)


def test_barrier_turns_to_the_turn_side_in_a_head_on_conflict():
    """Contact 1.5 s ahead (the filter idle) the liveness bias turns each vehicle to its left."""
    pos = np.array([[-2.0, 0.0], [2.0, 0.0]])
    vel = np.array([[1.0, 0.0], [-1.0, 0.0]])
    u = drca.step(pos, vel, Z2, BAR, vel_des_ne_m_s=vel).u_ne_m_s2
    assert u[0, 1] < -0.5 and u[1, 1] > 0.5          # north-flyer west, south-flyer east
    u_r = drca.step(pos, vel, Z2, DrcaParams(maneuver="barrier", turn="right"),
                    vel_des_ne_m_s=vel).u_ne_m_s2
    assert u_r[0, 1] > 0.5 and u_r[1, 1] < -0.5


def test_barrier_bias_waits_for_a_conflict_within_its_horizon():
    """Head-on at 2 m/s closing, 5.2 m apart: contact in 2.1 s (at d_sep). With the 2 s horizon
    nobody turns yet; at 3.5 m (contact in 1.25 s, the filter still idle) both do; an infinite
    horizon turns at once."""
    vel = np.array([[1.0, 0.0], [-1.0, 0.0]])
    for half_m, turns in ((2.6, False), (1.75, True)):
        pos = np.array([[-half_m, 0.0], [half_m, 0.0]])
        u = drca.step(pos, vel, Z2, BAR, vel_des_ne_m_s=vel).u_ne_m_s2
        assert (np.abs(u[:, 1]) > 0.5).all() == turns, (half_m, u)
    pos = np.array([[-2.6, 0.0], [2.6, 0.0]])
    far = DrcaParams(maneuver="barrier", barrier_bias_horizon_s=float("inf"))
    u = drca.step(pos, vel, Z2, far, vel_des_ne_m_s=vel).u_ne_m_s2
    assert u[0, 1] < -0.5 and u[1, 1] > 0.5


def test_barrier_contact_time_is_the_first_touch_at_d():
    from gcs.core import barrier

    one = np.array([1.0])
    # head-on 5 m, closing 2 m/s, d 1 m: (5 - 1)/2; already within d: 0; offset 0.6 m at 1 m/s
    assert barrier.contact_time_s(5 * one, 0 * one, 2 * one, 0 * one, one)[0] == pytest.approx(2.0)
    assert barrier.contact_time_s(0.5 * one, 0 * one, 1 * one, 0 * one, one)[0] == 0.0
    assert barrier.contact_time_s(3 * one, 0.6 * one, 1 * one, 0 * one, one)[0] == pytest.approx(
        3.0 - 0.8)


def test_barrier_parameter_rules_name_the_parameter():
    from gcs.core.params import ParamError

    with pytest.raises(ParamError, match=r"maneuver: must be one of"):
        DrcaParams(maneuver="zigzag")
    with pytest.raises(ParamError, match=r"gamma_m: .* barrier's sensing need"):
        DrcaParams(maneuver="barrier", gamma_m=2.2)
    with pytest.raises(ParamError, match=r"barrier_turn_deg: must be <= 90"):
        DrcaParams(barrier_turn_deg=120.0)
    with pytest.raises(ParamError, match=r"barrier_bias_horizon_s: must be a number > 0"):
        DrcaParams(barrier_bias_horizon_s=0.0)
    with pytest.raises(ParamError, match=r"barrier_brake_m_s2: must be in"):
        DrcaParams(barrier_brake_m_s2=6.0)
    with pytest.raises(ParamError, match=r"barrier_approach_s: must be a finite number >= 0"):
        DrcaParams(barrier_approach_s=float("nan"))
    assert DrcaParams(maneuver="barrier").brake_m_s2 == pytest.approx(0.5 * P.u_max_m_s2)
