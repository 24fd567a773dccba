"""The input gates: no sample the gate refuses reaches state, and no state reaches DRCA non-finite.

Each attack of issue 10 that one sample can make (NaN velocity, absurd positions, a mocap frame
stamped an hour ahead, a frozen body) is replayed against the pure parts, in virtual time.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from drca_common.mocap_wire import encode_frame
from gcs.core.command import run_path, setpoints_sane
from gcs.core.fleet_state import StateFusion
from gcs.core.monitor import VelocityMonitor
from gcs.core.params import DrcaParams
from gcs.core.plausibility import Plausibility
from gcs.io.mocap import RESYNC_FRAMES, MocapTracker
from gcs.settings import DAEMON_DRCA, MocapSettings

GATE = Plausibility()
hostile = st.one_of(st.floats(allow_nan=True, allow_infinity=True),
                    st.sampled_from([1e30, -1e30, 3e38, np.nan, np.inf, -np.inf]))


@settings(max_examples=200, deadline=None)
@given(tel_pos=hnp.arrays(float, (4, 3), elements=hostile),
       tel_vel=hnp.arrays(float, (4, 3), elements=hostile),
       mocap_pos=hnp.arrays(float, (4, 3), elements=hostile),
       mocap_vel=hnp.arrays(float, (4, 3), elements=hostile),
       mocap_fresh=hnp.arrays(bool, 4))
@example(tel_pos=np.array([[1.34078079e154, 0, 0]] + [[0.0, 0, 0]] * 3), tel_vel=np.zeros((4, 3)),
         mocap_pos=np.zeros((4, 3)), mocap_vel=np.zeros((4, 3)),
         mocap_fresh=np.ones(4, bool))                  # telemetry vs mocap overflowed (CI)
def test_fused_state_is_always_finite_and_plausible(tel_pos, tel_vel, mocap_pos, mocap_vel,
                                                   mocap_fresh):
    """Whatever arrives, a fresh row is finite and inside the limits; the rest are not fresh."""
    fusion = StateFusion(4, d_sep_m=1.0)
    for now in (0.0, 0.02):
        snap = fusion.fuse(now, mocap_pos=mocap_pos, mocap_vel=mocap_vel,
                           mocap_age_s=np.where(mocap_fresh, 0.01, np.inf), mocap_timeout_s=0.1,
                           tel_pos=tel_pos, tel_vel=tel_vel, tel_age_s=np.full(4, 0.01),
                           tel_timeout_s=0.3, link_up=np.ones(4, bool))
        fresh = snap.fresh
        assert GATE.sample_ok(snap.pos_ned_m[fresh], snap.vel_ned_m_s[fresh]).all()
        known = np.isfinite(snap.pos_ned_m).all(axis=1)
        assert np.isfinite(snap.vel_ned_m_s[known]).all()
        assert np.isfinite(snap.d_sep_m).all()


def _one(fusion: StateFusion, now: float, pos, vel):
    return fusion.fuse(now, mocap_pos=np.zeros((1, 3)), mocap_vel=np.zeros((1, 3)),
                       mocap_age_s=np.array([np.inf]), mocap_timeout_s=0.1,
                       tel_pos=np.array([pos], float), tel_vel=np.array([vel], float),
                       tel_age_s=np.array([0.01]), tel_timeout_s=0.3, link_up=np.array([True]))


@pytest.mark.parametrize(("pos", "vel"), [
    ((1.0, 2.0, -1.0), (np.nan, 0.0, 0.0)),       # the datagram that crashed the daemon
    ((1e30, 2.0, -1.0), (0.0, 0.0, 0.0)),
    ((1.0, 2.0, -1.0), (3e38, 0.0, 0.0)),
    ((1.0, 2.0, -1e9), (0.0, 0.0, 0.0)),
    ((1.0, 2.0, -1.0), (np.inf, 0.0, 0.0)),
])
def test_a_bad_telemetry_sample_is_dropped_counted_and_the_vehicle_goes_stale(pos, vel):
    fusion = StateFusion(1, d_sep_m=1.0)
    good = _one(fusion, 0.0, (1.0, 2.0, -1.0), (0.5, 0.0, 0.0))
    assert good.source == ("telemetry",)
    bad = _one(fusion, 0.02, pos, vel)
    assert bad.source == ("last_known",) and not bad.fresh[0]
    np.testing.assert_array_equal(bad.pos_ned_m[0], [1.0, 2.0, -1.0])
    assert fusion.rejected_telemetry[0] == 1
    assert _one(fusion, 0.04, (1.01, 2.0, -1.0), (0.5, 0.0, 0.0)).source == ("telemetry",)


def test_a_teleport_is_refused_until_the_speed_limit_could_explain_it():
    fusion = StateFusion(1, d_sep_m=1.0)
    _one(fusion, 0.0, (0.0, 0.0, -1.0), (0.0, 0.0, 0.0))
    assert _one(fusion, 0.02, (40.0, 0.0, -1.0), (0.0, 0.0, 0.0)).source == ("last_known",)
    # 40 m at 30 m/s plus the slack: plausible again once 1.3 s have passed without a sample
    t_ok = (40.0 - GATE.jump_slack_m) / GATE.max_speed_m_s
    assert _one(fusion, t_ok + 0.05, (40.0, 0.0, -1.0), (0.0, 0.0, 0.0)).source == ("telemetry",)


class Clock:
    def __init__(self) -> None:
        self.t = 100.0

    def __call__(self) -> float:
        return self.t


def _frame(k: int, t_us: int, north_m: float = 1.0, body: int = 1) -> bytes:
    # mocap ENU: x east, y north, z up
    return encode_frame(k, t_us, np.array([body]), np.array([[0.0, north_m, 1.0]]),
                        np.array([[1.0, 0.0, 0.0, 0.0]]))


def _fly(tracker: MocapTracker, clock: Clock, k0: int, n: int, t0_us: int, v_m_s: float = 0.5):
    """n frames at 100 Hz of a body flying north at v_m_s; the clock follows the frames."""
    for k in range(k0, k0 + n):
        clock.t += 0.01
        tracker.feed(_frame(k, t0_us + k * 10_000, north_m=v_m_s * k * 0.01))


def test_a_frame_stamped_an_hour_ahead_is_dropped_and_the_body_stays_tracked():
    clock = Clock()
    tracker = MocapTracker([1], MocapSettings(), clock)
    _fly(tracker, clock, 0, 50, 5_000_000)
    tracker.feed(_frame(50, 5_000_000 + 3600 * 1_000_000, north_m=20.0))      # the attack
    assert tracker.stats.future_frames == 1
    _fly(tracker, clock, 51, 20, 5_000_000)                                     # 0.2 s on
    assert tracker.age_s()[0] < 0.02
    assert tracker.filter.pos_m[0, 0] == pytest.approx(0.5 * 70 * 0.01, abs=0.02)
    assert tracker.filter.vel_m_s[0, 0] == pytest.approx(0.5, abs=0.1)


def test_an_absurd_body_position_is_dropped_and_not_counted_as_fresh():
    clock = Clock()
    tracker = MocapTracker([1], MocapSettings(), clock)
    _fly(tracker, clock, 0, 10, 0)
    clock.t += 0.05
    tracker.feed(_frame(10, 100_000, north_m=1e30))
    tracker.feed(_frame(11, 110_000, north_m=np.float32(3e38)))
    assert tracker.stats.implausible_bodies == 2
    assert tracker.age_s()[0] == pytest.approx(0.05)               # its last good frame
    assert abs(tracker.filter.pos_m[0, 0]) < 1.0


def test_a_restarted_mocap_clock_is_learnt_again_after_a_run_of_consistent_frames():
    clock = Clock()
    tracker = MocapTracker([1], MocapSettings(), clock)
    _fly(tracker, clock, 0, 10, 50_000_000)
    _fly(tracker, clock, 10, RESYNC_FRAMES + 5, 0)     # sender restarted: its clock is near 0
    assert tracker.stats.clock_resyncs == 1
    assert tracker.stats.late_frames == RESYNC_FRAMES
    assert tracker.age_s()[0] < 0.02


def test_a_frozen_body_raises_the_monitor_within_a_second():
    """Commanded to move and reporting 1 m/s while mocap shows it standing still."""
    mon = VelocityMonitor(1)
    raised_at = None
    for k in range(100):
        if mon.update(np.array([[1.0, 0.0]]), np.zeros((1, 2)), np.array([True]), 0.02,
                      commanded_vel_ne_m_s=np.array([[1.0, 0.0]]))[0]:
            raised_at = k * 0.02
            break
    assert raised_at is not None and raised_at < 1.0


def test_a_vehicle_told_to_hover_is_not_taken_for_frozen():
    mon = VelocityMonitor(1)
    for _ in range(100):
        mon.update(np.array([[0.1, 0.0]]), np.zeros((1, 2)), np.array([True]), 0.02,
                   commanded_vel_ne_m_s=np.zeros((1, 2)))
    assert not mon.alarm[0]


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(2, 8),
       overrides=st.sampled_from([{}, {"maneuver": "barrier"}, DAEMON_DRCA]))
def test_setpoint_gate_passes_every_command_the_velocity_path_can_make(seed, n, overrides):
    """The gate catches garbage, not DRCA: the barrier on a 1 s velocity loop asks v + u tau,
    up to s_max + u_max 1 s (CI: a refused barrier setpoint became a zero-velocity hold
    0.8 s before a pair went below d_sep on the realistic PX4)."""
    params = DrcaParams(**overrides)
    rng = np.random.default_rng(seed)
    pos = np.column_stack([rng.uniform(-2, 2, (n, 2)), np.full(n, -1.0)])
    speed = rng.uniform(0, params.s_max_m_s, n)
    heading = rng.uniform(-np.pi, np.pi, n)
    vel = np.column_stack([speed * np.cos(heading), speed * np.sin(heading), np.zeros(n)])
    v_d = np.column_stack([rng.uniform(-1.25, 1.25, (n, 2)), np.zeros(n)])
    out = run_path("velocity", pos, vel, v_d, params)
    assert setpoints_sane(out, params).all(), out.setpoint_vel_ned_m_s


@pytest.mark.parametrize("path", ["velocity", "acceleration"])
def test_setpoint_gate_passes_drca_output_and_refuses_absurd_values(path):
    params = DrcaParams()
    rng = np.random.default_rng(1)
    pos = np.column_stack([rng.uniform(-5, 5, (6, 2)), np.full(6, -1.0)])
    vel = np.column_stack([rng.uniform(-1, 1, (6, 2)), np.zeros(6)])
    v_d = np.column_stack([rng.uniform(-1.25, 1.25, (6, 2)), np.full(6, -0.3)])
    out = run_path(path, pos, vel, v_d, params)
    assert setpoints_sane(out, params).all()
    broken = out.setpoint_vel_ned_m_s if path == "velocity" else out.setpoint_acc_ned_m_s2
    broken[0, 0], broken[1, 1] = np.nan, 1e30
    out.setpoint_vel_ned_m_s[2, 2] = 40.0
    assert setpoints_sane(out, params).tolist() == [False, False, False, True, True, True]


_ANY_FLOAT = st.one_of(st.floats(allow_nan=True, allow_infinity=True),
                      st.sampled_from([0.0, 3.0, 6.9, 1e300, -1e300, 1.3e308]))


@settings(max_examples=300, deadline=None)
@example(path="velocity", vel=np.full((5, 3), 1.3e308), acc=np.zeros((5, 3)))   # hypot overflows
@given(path=st.sampled_from(["velocity", "acceleration"]),
       vel=hnp.arrays(np.float64, (5, 3), elements=_ANY_FLOAT),
       acc=hnp.arrays(np.float64, (5, 3), elements=_ANY_FLOAT))
def test_setpoint_gate_is_its_rule_on_any_floats(path, vel, acc):
    """Row by row: the vertical velocity finite and within SETPOINT_MAX_VERTICAL_M_S, the
    path's horizontal vector finite and its norm within the path's limit, nothing else."""
    import math

    from gcs.core import command

    params = DrcaParams()
    out = run_path(path, np.zeros((5, 3)), np.zeros((5, 3)), np.zeros((5, 3)), params)
    out = dataclasses.replace(out, setpoint_vel_ned_m_s=vel, setpoint_acc_ned_m_s2=acc)
    h, limit = ((vel, command.SETPOINT_SPEED_FACTOR * (params.s_max_m_s + params.u_max_m_s2
                                                       * command.velocity_gain_s(params)))
                if path == "velocity" else
                (acc, command.SETPOINT_ACCEL_FACTOR * params.u_max_m_s2))
    rule = [math.isfinite(v[2]) and abs(v[2]) <= command.SETPOINT_MAX_VERTICAL_M_S
            and math.isfinite(a[0]) and math.isfinite(a[1]) and math.hypot(a[0], a[1]) <= limit
            for v, a in zip(vel.tolist(), h.tolist(), strict=True)]
    assert setpoints_sane(out, params).tolist() == rule


def test_a_late_frame_counts_its_lateness_in_the_measurement_age():
    """A frame 0.19 s late (within the late tolerance) is used, and the tracker knows that it
    describes the body as it was 0.19 s before it arrived."""
    clock = Clock()
    tracker = MocapTracker([1], MocapSettings(), clock)
    _fly(tracker, clock, 0, 10, 0)
    assert tracker.measurement_age_s()[0] == pytest.approx(0.0, abs=1e-9)
    clock.t += 0.2        # frame 10 is due 0.01 s after frame 9: it arrives 0.19 s late
    tracker.feed(_frame(10, 100_000, north_m=0.05))
    assert tracker.stats.late_frames == 0 and tracker.age_s()[0] == pytest.approx(0.0)
    assert tracker.measurement_age_s()[0] == pytest.approx(0.19, abs=1e-6)


def test_the_monitor_allows_what_a_vehicle_can_change_between_late_measurements():
    """A vehicle accelerating at 1.4 m/s^2 whose mocap frames describe it 0.3 s late reads
    0.42 m/s slower on mocap than it reports: with the slack for 0.3 s at 2.83 m/s^2 that is no
    disagreement; the same error with fresh frames (no slack) is one."""
    for slack, trips in ((2.83 * 0.3, False), (0.0, True)):
        mon = VelocityMonitor(1)
        for k in range(100):
            true_v = min(1.4 * k * 0.02, 1.0)
            mocap_v = max(true_v - 0.42, 0.0)
            mon.update(np.array([[true_v, 0.0]]), np.array([[mocap_v, 0.0]]), np.array([True]),
                       0.02, commanded_vel_ne_m_s=np.array([[1.0, 0.0]]),
                       slack_m_s=np.array([slack]))
        assert bool(mon.alarm[0]) is trips, slack
