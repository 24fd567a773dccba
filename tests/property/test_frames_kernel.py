"""The compiled frame transforms (gcs/kernels/frames_numba.py) are the numpy references
(gcs.io.geo.to_fleet, into_vehicles): the same arrays on any rotation, offset and vector,
hostile values included (a NaN or an infinity stays where the reference puts it)."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from gcs.io import geo
from gcs.kernels import frames_numba

VALUES = st.one_of(st.floats(-1e4, 1e4, width=64),
                   st.sampled_from([0.0, -0.0, 1e200, -1e200, np.inf, -np.inf, np.nan]))


@st.composite
def frames(draw):
    n = draw(st.integers(0, 12))
    theta = draw(arrays(float, n, elements=st.floats(-np.pi, np.pi)))
    c, s = np.cos(theta), np.sin(theta)
    rot = np.stack([np.stack([c, -s], -1), np.stack([s, c], -1)], 1).reshape(n, 2, 2)
    return (draw(arrays(float, (n, 2), elements=VALUES)), rot,
            draw(arrays(float, n, elements=VALUES)),
            draw(arrays(float, (n, 3), elements=VALUES)),
            draw(arrays(float, (n, 3), elements=VALUES)))


def same(out: np.ndarray, ref: np.ndarray) -> None:
    assert out.shape == ref.shape and out.dtype == ref.dtype
    np.testing.assert_allclose(out, ref, rtol=1e-12, atol=1e-9)   # NaNs where the reference's


@settings(max_examples=300, deadline=None)
@given(frames())
def test_to_fleet_is_the_reference(args) -> None:
    with np.errstate(all="ignore"):
        ref_pos, ref_vel = geo.to_fleet(*args)
    pos, vel = frames_numba.to_fleet(*args)
    same(pos, ref_pos)
    same(vel, ref_vel)


@settings(max_examples=300, deadline=None)
@given(frames())
def test_into_vehicles_is_the_reference_and_undoes_to_fleet(args) -> None:
    _, rot, _, _, vec = args
    with np.errstate(all="ignore"):
        ref = geo.into_vehicles(rot, vec)
    same(frames_numba.into_vehicles(rot, vec), ref)
    finite = np.isfinite(vec).all(axis=1) & (np.abs(vec) < 1e100).all(axis=1)
    _, back = geo.to_fleet(np.zeros((len(vec), 2)), rot, np.zeros(len(vec)), vec, ref)
    np.testing.assert_allclose(back[finite], vec[finite], rtol=0, atol=1e-9)


def test_views_and_other_dtypes_reuse_the_warm_up_signature() -> None:
    # a new signature would be compiled in the tick that first meets it (seconds)
    frames_numba.warm_up()
    before = (len(frames_numba._to_fleet.signatures), len(frames_numba._into_vehicles.signatures))
    table = np.arange(24, dtype=np.float32).reshape(4, 6)        # views of a wider table
    rot = np.tile(np.eye(2), (4, 1, 1))[:, ::-1, ::-1]
    frames_numba.to_fleet(table[:, :2], rot, table[:, 5], table[:, :3], table[:, 3:])
    frames_numba.into_vehicles(rot, table[:, 3:])
    assert (len(frames_numba._to_fleet.signatures),
            len(frames_numba._into_vehicles.signatures)) == before == (1, 1)
