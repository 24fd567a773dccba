"""The compiled velocity bias (gcs/kernels/bias_numba.py) is the numpy reference
(gcs.core.estimation.VelocityBias): the same bias and the same state after every sample, over
sequences whose samples repeat, go back in time, jump, come after gaps, overflow and are NaN."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from gcs.core.estimation import VelocityBias
from gcs.kernels.bias_numba import CompiledVelocityBias

N = 4
STATE = ("bias_ne_m_s", "applied_ne_m_s", "_t_s", "_pos_ne_m", "_vel_ne_m_s")
STEPS = st.sampled_from([0.0, 0.0005, 0.02, 0.033, 0.033, 0.033, 0.2, 0.6, -1.0])
VALUES = st.one_of(st.floats(-3.0, 3.0, width=64), st.integers(-8, 8).map(lambda k: 0.25 * k),
                   st.sampled_from([1e300, -1e300, np.inf, -np.inf, np.nan]))


@st.composite
def samples(draw):
    return (draw(arrays(float, N, elements=STEPS)),
            draw(arrays(float, (N, 2), elements=VALUES)),
            draw(arrays(float, (N, 2), elements=VALUES)))


@settings(max_examples=300, deadline=None)
@given(st.lists(samples(), min_size=1, max_size=40), st.sampled_from([0.3, 1.0]))
def test_the_compiled_bias_is_the_reference(sequence, tau_s) -> None:
    ref, out = VelocityBias(N, tau_s=tau_s), CompiledVelocityBias(N, tau_s=tau_s)
    t, pos = np.zeros(N), np.zeros((N, 2))
    for step, move, vel in sequence:
        with np.errstate(all="ignore"):
            t = t + step
            pos = pos + move * 0.05          # mostly a plausible track, sometimes not
        np.testing.assert_allclose(out.update(t, pos, vel), ref.update(t, pos, vel),
                                   rtol=0, atol=1e-12)
        for name in STATE:
            np.testing.assert_allclose(getattr(out, name), getattr(ref, name), rtol=0,
                                       atol=1e-12, err_msg=name)


def test_views_reuse_the_warm_up_signature() -> None:
    # a new signature would be compiled in the tick that first meets it (seconds)
    from gcs.kernels import bias_numba
    bias_numba.warm_up()
    table = np.zeros((3, 6))                   # the daemon passes columns of (N, 3) arrays
    CompiledVelocityBias(3).update(np.zeros(3), table[:, :2], table[:, 3:5])
    assert len(bias_numba._update.signatures) == 1
