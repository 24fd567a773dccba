"""The compiled setpoint encoder (gcs/kernels/setpoint_numba.py) writes the bytes of the numpy
reference (drca_common.setpoint_frames, itself pymavlink's bytes: tests/unit/
test_setpoint_frames.py), for every sender, sequence number, target and velocity, including
the values float32 cannot hold."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from drca_common.setpoint_frames import velocity_frames
from gcs.kernels.setpoint_numba import SIZE, encode_send

BYTE = st.integers(0, 255)
VELOCITY = st.one_of(st.floats(-50, 50, width=64), st.sampled_from(
    [0.0, -0.0, 1e-45, 3.5e38, -1e300, np.inf, -np.inf, np.nan]))


@settings(max_examples=300, deadline=None)
@given(st.integers(1, 40).flatmap(lambda k: st.tuples(
    arrays(np.int64, k, elements=BYTE), arrays(np.int64, k, elements=BYTE),
    arrays(np.int64, k, elements=BYTE), arrays(np.int64, k, elements=st.integers(1, 255)),
    arrays(float, (k, 3), elements=VELOCITY))))
def test_frames_are_the_references_byte_for_byte(rows):
    seq, src, comp, target, vel = rows
    with np.errstate(over="ignore"):              # 1e300 m/s becomes inf in float32 in both
        ref = velocity_frames(src, comp, seq, target, vel)
        frames, written = encode_send(np.full(len(seq), -1), seq, src, comp, target, vel)
    assert frames.shape == (len(seq), SIZE)
    assert [f.tobytes() for f in frames] == ref
    assert (written == 0).all()                   # no socket: nothing written
