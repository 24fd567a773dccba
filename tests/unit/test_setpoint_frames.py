"""The batched velocity-setpoint encoder against pymavlink's packer, byte for byte."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp
from pymavlink.dialects.v20 import common as mav

from drca_common.mavlink_codec import Codec
from drca_common.setpoint_frames import MASK_VELOCITY, velocity_frames


def _pymavlink(src: int, comp: int, seq: int, targets, vel) -> list[bytes]:
    codec = Codec(src, component=comp)
    codec.mav.seq = seq
    return [codec.encode_one(codec.velocity_message(t, v)) for t, v in zip(targets, vel,
                                                                          strict=True)]


@settings(max_examples=200, deadline=None)
@given(st.integers(1, 255), st.integers(0, 255), st.integers(0, 255),
       st.integers(1, 12).flatmap(lambda k: st.tuples(
           hnp.arrays(np.int64, k, elements=st.integers(1, 255)),
           hnp.arrays(np.float64, (k, 3), elements=st.floats(-50, 50, width=32)))))
def test_batched_frames_are_pymavlinks_and_decode(src, comp, seq, rows):
    targets, vel = rows
    frames = velocity_frames(src, comp, seq, targets, vel)
    assert frames == _pymavlink(src, comp, seq, targets, vel)
    parser = mav.MAVLink(None)
    msgs = parser.parse_buffer(b"".join(frames))
    assert [m.target_system for m in msgs] == targets.tolist()
    np.testing.assert_array_equal([[m.vx, m.vy, m.vz] for m in msgs], vel.astype(np.float32))


def test_frames_of_several_senders_in_one_batch_take_each_codecs_sequence():
    a, b = Codec(250, component=190), Codec(251, component=190)
    a.mav.seq, b.mav.seq = 254, 7
    seqs = np.array([a.take_seq(), a.take_seq(), a.take_seq(), b.take_seq()])
    assert seqs.tolist() == [254, 255, 0, 7] and (a.mav.seq, b.mav.seq) == (1, 8)
    vel = np.arange(12.0).reshape(4, 3)
    frames = velocity_frames(np.array([250, 250, 250, 251]), 190, seqs,
                             np.array([1, 2, 3, 1]), vel)
    assert frames[:3] == _pymavlink(250, 190, 254, [1, 2, 3], vel[:3])
    assert frames[3:] == _pymavlink(251, 190, 7, [1], vel[3:])
    assert not a.signs and Codec(250, signing_key=bytes(32)).signs
    assert MASK_VELOCITY == 0x0DC7
