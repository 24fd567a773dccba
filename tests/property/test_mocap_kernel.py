"""The compiled mocap ingest (gcs/kernels/mocap_numba.py, gcs.io.mocap.CompiledMocapTracker) is
the numpy reference (MocapTracker._use_bodies): the same filter state, attitudes, arrivals,
lateness, counters and frame hooks after every datagram, over sequences of frames with
untracked, unknown, duplicated, non-finite, out-of-volume and jumping bodies, repeated and
reordered timestamps, and malformed datagrams. Exactly on the rotations a lab configures (axes
permuted and flipped); to 1e-9 on any rotation."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from drca_common.mocap_wire import encode_frame
from gcs.core.plausibility import Plausibility
from gcs.io.mocap import MOCAP_PLAUSIBILITY, CompiledMocapTracker, MocapTracker
from gcs.settings import MocapSettings

#: float32 on the wire: multiples of 0.25 are exact, so the gates' limits are met exactly
LATTICE = st.integers(-20, 20).map(lambda k: 0.25 * k)
COORDS = st.one_of(LATTICE, st.floats(-6.0, 6.0, width=32), st.sampled_from(
    [4.0, -4.0, 2.5, 1000.0, 1000.25, -5.0, 3e38, -3e38, np.inf, -np.inf, np.nan]))
TIGHT = Plausibility(horizontal_m=4.0, up_min_m=-1.0, up_max_m=2.5, max_speed_m_s=2.0,
                     jump_slack_m=0.0)


def _signed_permutations() -> list[np.ndarray]:
    out = []
    for perm in itertools.permutations(range(3)):
        for signs in itertools.product((1.0, -1.0), repeat=3):
            rot = np.zeros((3, 3))
            rot[range(3), perm] = signs
            out.append(rot)
    return out


AXES = _signed_permutations()


@st.composite
def frames(draw, n_bodies: int, coords=COORDS):
    """(now advance [s], timestamp step [us], datagram) sequences."""
    out = []
    for _ in range(draw(st.integers(1, 8))):
        if draw(st.integers(0, 9)) == 0:       # a malformed datagram now and then
            out.append((0.01, 0, draw(st.binary(max_size=40))))
            continue
        k = draw(st.integers(0, n_bodies + 2))
        ids = draw(arrays(np.int64, k, elements=st.integers(0, n_bodies + 1)))  # 0, n+1: unknown
        pos = draw(arrays(np.float64, (k, 3), elements=coords))
        quat = draw(arrays(np.float64, (k, 4), elements=st.floats(-1, 1, width=32)))
        tracked = draw(arrays(bool, k))
        # 250 ms: dt exact, so TIGHT's jump limit (2 m/s * 0.25 s) is met exactly; 1 ms from
        # 0: dt is the filter's min_dt_s itself
        step_us = draw(st.sampled_from([250_000, 10_000, 1_000, 0, 500, 300_000, 600_000,
                                        -5_000]))
        # mostly as the frame's clock went; else early or late against it (dropped)
        advance_s = draw(st.sampled_from([max(step_us, 0) * 1e-6, 0.0, 0.01, 0.2]))
        out.append((advance_s, step_us, (ids, pos, quat, tracked)))
    return out


def _fly(n_bodies, seq, rotation, offset, gate, start_us=5_000_000):
    """Both trackers fed ``seq``; every state and counter of each."""
    now = [100.0]
    cfg = MocapSettings(rotation=tuple(map(tuple, rotation)), offset_m=offset)
    body_ids = list(range(1, n_bodies + 1))
    trackers = [cls(body_ids, cfg, lambda: now[0], gate)
                for cls in (MocapTracker, CompiledMocapTracker)]
    hooks = [0, 0]
    for j, t in enumerate(trackers):
        t.on_frame_used = lambda j=j: hooks.__setitem__(j, hooks[j] + 1)
    stamp_us, number = start_us, 0
    for advance_s, step_us, frame in seq:
        now[0] += advance_s
        if isinstance(frame, bytes):
            data = frame
        else:
            stamp_us, number = max(stamp_us + step_us, 0), number + 1
            data = encode_frame(number, stamp_us, *frame)
        for t in trackers:
            t.feed(data)
    return [(t.filter.pos_m, t.filter.vel_m_s, t.filter.t_s, t.quat_wxyz, t.rx_t_s, t.late_s,
             t.last_rx_s, t.stats, hooks[j]) for j, t in enumerate(trackers)]


@settings(max_examples=300, deadline=None)
@given(st.integers(1, 5).flatmap(lambda n: st.tuples(st.just(n), frames(n))),
       st.sampled_from(AXES), st.sampled_from([(0.0, 0.0, 0.0), (0.25, -1.5, 0.5)]),
       st.sampled_from([MOCAP_PLAUSIBILITY, TIGHT]), st.sampled_from([0, 5_000_000]))
def test_compiled_ingest_is_the_reference_on_a_labs_axes(case, rotation, offset, gate,
                                                         start_us):
    n, seq = case
    ref, out = _fly(n, seq, rotation, offset, gate, start_us)
    for a, b in zip(ref[:6], out[:6], strict=True):
        np.testing.assert_array_equal(b, a)          # NaN where the reference has NaN
    assert out[6:] == ref[6:]                        # last arrival, counters, frame hooks


@settings(max_examples=150, deadline=None)
@given(st.integers(1, 5).flatmap(lambda n: st.tuples(
    st.just(n), frames(n, st.floats(-3.0, 3.0, width=32)))),
    arrays(np.float64, 3, elements=st.floats(-np.pi, np.pi)))
def test_compiled_ingest_is_the_reference_on_any_rotation(case, angles):
    n, seq = case
    (a, b, c), (ca, cb, cc) = np.sin(angles), np.cos(angles)
    rz = np.array([[cc, -c, 0], [c, cc, 0], [0, 0, 1]])
    ry = np.array([[cb, 0, b], [0, 1, 0], [-b, 0, cb]])
    rx = np.array([[1, 0, 0], [0, ca, -a], [0, a, ca]])
    ref, out = _fly(n, seq, rz @ ry @ rx, (0.5, 0.25, -0.5), MOCAP_PLAUSIBILITY)
    for x, y in zip(ref[:6], out[:6], strict=True):
        np.testing.assert_allclose(y, x, rtol=1e-12, atol=1e-9)
    assert out[6:] == ref[6:]


def test_duplicated_body_keeps_the_last_sample_as_the_reference_does():
    """Two samples of one body in one frame: both judged on the state before the frame, the
    last written (a hostile or broken sender; numpy's fancy assignment keeps the last)."""
    seq = [(0.01, 10_000, (np.array([1, 2]), np.array([[1.0, 0, 1], [0, 1, 1]]),
                           np.tile([1.0, 0, 0, 0], (2, 1)), np.ones(2, bool))),
           (0.01, 10_000, (np.array([1, 1]), np.array([[1.0, 0.01, 1], [1.0, 0.02, 1]]),
                           np.tile([1.0, 0, 0, 0], (2, 1)), np.ones(2, bool)))]
    ref, out = _fly(2, seq, np.eye(3), (0.0, 0.0, 0.0), MOCAP_PLAUSIBILITY)
    for a, b in zip(ref[:6], out[:6], strict=True):
        np.testing.assert_array_equal(b, a)
    assert out[0][0, 1] == pytest.approx(0.3 * 0.02, rel=1e-6)      # not 0.3 * 0.01
    assert out[6:] == ref[6:]


def _one_body(*samples):
    """Frames of body 1 alone: (timestamp step [us], position)."""
    return [(step_us * 1e-6, step_us, (np.array([1]), np.array([pos], float),
                                       np.array([[1.0, 0, 0, 0]]), np.ones(1, bool)))
            for step_us, pos in samples]


def test_a_jump_exactly_at_the_speed_limit_passes_in_both():
    """2 m/s for 0.25 s with no slack: 0.5 m is allowed, 0.5 m and a little is not."""
    for jump_m, refused in ((0.5, 0), (0.5 + 2**-10, 1)):
        ref, out = _fly(1, _one_body((0, (0.0, 0.0, 1.0)), (250_000, (jump_m, 0.0, 1.0))),
                        np.eye(3), (0.0, 0.0, 0.0), TIGHT, start_us=0)
        assert ref[7].implausible_bodies == out[7].implausible_bodies == refused
        assert ref[7].future_frames == ref[7].late_frames == 0
        for a, b in zip(ref[:6], out[:6], strict=True):
            np.testing.assert_array_equal(b, a)


def test_a_frame_exactly_min_dt_after_the_last_updates_the_filter_in_both():
    ref, out = _fly(1, _one_body((0, (0.0, 0.0, 1.0)), (1_000, (0.001, 0.0, 1.0))),
                    np.eye(3), (0.0, 0.0, 0.0), MOCAP_PLAUSIBILITY, start_us=0)
    assert ref[2][0] == out[2][0] == 1e-3                # the filter's time moved: fresh
    for a, b in zip(ref[:6], out[:6], strict=True):
        np.testing.assert_array_equal(b, a)
