"""The velocity bias (gcs.core.estimation.VelocityBias): zero for an autopilot whose position
follows its reported velocity, the offset for one whose estimate is off (PX4 SIH's rotated
velocity on a straight leg), and never thrown by resets, repeats, gaps or hostile samples."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from gcs.core.estimation import VelocityBias

RATE_HZ = 30.0        # PX4's and ArduCopter's LOCAL_POSITION_NED, about


def fly(bias: VelocityBias, true_vel, reported_vel, seconds: float, pos0=None,
        t0_s: float = 0.0) -> tuple[np.ndarray, float]:
    """Samples at RATE_HZ: the positions follow ``true_vel`` (N, 2), the reports say
    ``reported_vel``; returns the last position and time."""
    pos = np.zeros_like(true_vel) if pos0 is None else pos0.copy()
    t = t0_s
    for _ in range(int(seconds * RATE_HZ)):
        t += 1.0 / RATE_HZ
        pos = pos + true_vel / RATE_HZ
        bias.update(np.full(len(pos), t), pos, reported_vel)
    return pos, t


def rotate(v: np.ndarray, deg: float) -> np.ndarray:
    c, s = np.cos(np.radians(deg)), np.sin(np.radians(deg))
    return v @ np.array([[c, s], [-s, c]])


def test_a_position_that_follows_the_reported_velocity_has_no_bias() -> None:
    bias = VelocityBias(3)
    vel = np.array([[1.0, 0.0], [-0.7, 0.4], [0.0, 0.0]])
    fly(bias, vel, vel, 5.0)
    np.testing.assert_allclose(bias.bias_ne_m_s, 0.0, atol=1e-9)


def test_a_rotated_estimate_is_learnt_within_a_few_time_constants() -> None:
    # PX4 SIH on a 1 m/s leg: its velocity 20-35 degrees off the way its position moves
    bias = VelocityBias(2, tau_s=1.0)
    true = np.array([[1.0, 0.3], [-0.8, -0.3]])
    reported = np.stack([rotate(true[0], 17.0), rotate(true[1], -35.0)])
    fly(bias, true, reported, 1.0)
    one_tau = bias.bias_ne_m_s.copy()
    fly(bias, true, reported, 3.0, t0_s=1.0)
    offset = true - reported
    err_1 = np.linalg.norm(one_tau - offset, axis=1) / np.linalg.norm(offset, axis=1)
    err_4 = np.linalg.norm(bias.bias_ne_m_s - offset, axis=1) / np.linalg.norm(offset, axis=1)
    assert (0.3 < err_1).all() and (err_1 < 0.45).all(), err_1     # exp(-1) = 0.37 left
    assert (err_4 < 0.03).all(), err_4
    # what DRCA flies on is what the positions do, but for the deadband
    np.testing.assert_allclose(reported + bias.bias_ne_m_s, true, atol=0.03)
    applied = bias.applied_ne_m_s
    np.testing.assert_allclose(np.linalg.norm(bias.bias_ne_m_s - applied, axis=1), 0.1, atol=1e-9)
    b = bias.bias_ne_m_s                                  # the same direction
    np.testing.assert_allclose(applied[:, 0] * b[:, 1] - applied[:, 1] * b[:, 0], 0.0, atol=1e-12)


def test_a_noise_sized_bias_is_not_applied() -> None:
    rng = np.random.default_rng(4)
    bias = VelocityBias(50)
    vel, pos, t = rng.normal(0, 1, (50, 2)), np.zeros((50, 2)), 0.0
    for _ in range(300):            # 10 s of positions with 2 cm of noise on the true track
        t += 1.0 / RATE_HZ
        pos = pos + vel / RATE_HZ
        bias.update(np.full(50, t), pos + rng.normal(0, 0.002, pos.shape), vel)
    assert 0.0 < np.abs(bias.bias_ne_m_s).max() < 0.1
    np.testing.assert_array_equal(bias.applied_ne_m_s, 0.0)


def test_an_estimator_reset_a_repeated_sample_and_a_gap_are_skipped() -> None:
    bias = VelocityBias(1)
    true, reported = np.array([[1.0, 0.0]]), np.array([[1.0, 0.4]])
    pos, t = fly(bias, true, reported, 2.0)
    learnt = bias.bias_ne_m_s.copy()
    bias.update(np.array([t]), pos, reported)                  # the same sample again (a tick
    np.testing.assert_array_equal(bias.bias_ne_m_s, learnt)    # between two reports)
    t += 1.0 / RATE_HZ
    pos = pos + np.array([[3.0, -2.0]])                        # the EKF reset its position
    bias.update(np.array([t]), pos, reported)
    np.testing.assert_array_equal(bias.bias_ne_m_s, learnt)
    bias.update(np.array([t + 2.0]), pos + 2.0 * true, reported)   # 2 s without a sample
    np.testing.assert_array_equal(bias.bias_ne_m_s, learnt)
    bias.update(np.array([t - 5.0]), pos, reported)            # a reboot: time went back
    np.testing.assert_array_equal(bias.bias_ne_m_s, learnt)
    fly(bias, true, reported, 3.0, pos0=pos, t0_s=t - 5.0)     # and it goes on from there
    np.testing.assert_allclose(bias.bias_ne_m_s, true - reported, atol=0.02)


def test_rows_are_independent_and_a_missing_row_keeps_its_bias() -> None:
    bias = VelocityBias(2)
    true, reported = np.array([[1.0, 0.0], [0.0, 1.0]]), np.array([[1.0, 0.5], [0.0, 1.0]])
    pos, t = fly(bias, true, reported, 3.0)
    before = bias.bias_ne_m_s.copy()
    assert abs(before[1]).max() < 1e-9 < abs(before[0]).max()
    pos[0] = np.nan                                           # row 0's sample is bad
    bias.update(np.array([t + 0.033, t + 0.033]), pos + np.array([[0, 0], [0.0, 0.033]]),
                reported)
    np.testing.assert_array_equal(bias.bias_ne_m_s[0], before[0])


@settings(max_examples=200, deadline=None)
@given(st.lists(st.tuples(
    arrays(float, 3, elements=st.one_of(st.floats(-1e3, 1e3), st.sampled_from(
        [np.nan, np.inf, -np.inf, 0.0]))),
    arrays(float, (3, 2), elements=st.one_of(st.floats(-1e6, 1e6), st.sampled_from(
        [np.nan, np.inf, -np.inf, 1e300]))),
    arrays(float, (3, 2), elements=st.one_of(st.floats(-50, 50), st.sampled_from(
        [np.nan, np.inf, 1e300])))), max_size=30))
def test_the_bias_stays_finite_and_within_its_limit_whatever_comes_in(samples) -> None:
    bias = VelocityBias(3, limit_m_s=1.0)
    for t, pos, vel in samples:
        out = bias.update(t, pos, vel)
        assert np.isfinite(out).all()
        assert (np.hypot(out[:, 0], out[:, 1]) <= 1.0 - 0.1 + 1e-12).all()
        assert np.isfinite(bias.bias_ne_m_s).all()
