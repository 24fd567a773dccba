"""The compiled guidance law and command-completion test (gcs/kernels/guidance_numba.py) are the
mission executor's numpy ones (gcs.mission.executor.guidance_law, command_done), to the bit, on
random executor states: every law code airborne or not, gotos before, at and past their end,
landings at the ground, takeoffs above, below and at their altitude, saturated and unsaturated
horizontal speeds and climbs, arrives inside, on and outside their radius."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from gcs.kernels.guidance_numba import command_done as compiled_done
from gcs.kernels.guidance_numba import guidance_law as compiled
from gcs.mission.executor import TAKEOFF_ALT_TOL_M
from gcs.mission.executor import command_done as reference_done
from gcs.mission.executor import guidance_law as reference

#: Values on a 0.25 lattice (so a goto ends exactly, a takeoff is exactly at its altitude, a
#: speed is exactly s_max) and anywhere between.
VALUES = st.one_of(st.integers(-12, 12).map(lambda k: 0.25 * k), st.floats(-5, 5, width=64))


@st.composite
def states(draw):
    n = draw(st.integers(1, 12))
    def vec(shape, elements=VALUES):
        return draw(arrays(float, shape, elements=elements))
    direction = vec((n, 3))
    norm = np.linalg.norm(direction, axis=1, keepdims=True)
    with np.errstate(over="ignore"):                       # a subnormal norm: not a unit
        direction = np.where(norm > 0, direction / np.where(norm > 0, norm, 1.0), 0.0)
    return (draw(st.sampled_from([0.0, 0.5, 3.0, 10.0])),                    # t_s
            draw(arrays(np.int64, n, elements=st.integers(0, 5))),          # law code
            draw(arrays(bool, n)),                                          # airborne
            np.abs(vec(n)), np.abs(vec(n)),                                 # speed, t_start
            vec((n, 3)), direction, np.abs(vec(n)),                         # start, dir, length
            vec((n, 3)), vec(n), vec((n, 3)),                               # carrot, target, pos
            draw(st.sampled_from([0.5, 1.0])), draw(st.sampled_from([0.25, 1.0, 2.0])),
            draw(st.sampled_from([0.25, 0.5])))                             # k_p, s_max, climb


def _assert_twins(reference_fn, compiled_fn, state):
    """Both outputs equal, element for element, and the executor's state untouched."""
    copies = [a.copy() if isinstance(a, np.ndarray) else a for a in state]
    for got, want in zip(compiled_fn(*copies), reference_fn(*state), strict=True):
        np.testing.assert_array_equal(got, want)
    for before, after in zip(state, copies, strict=True):
        if isinstance(before, np.ndarray):
            np.testing.assert_array_equal(after, before)


@settings(max_examples=500, deadline=None)
@given(states())
def test_compiled_guidance_is_the_reference_to_the_bit(state):
    _assert_twins(reference, compiled, state)


@st.composite
def finishing_states(draw):
    """An executor's arrays as command_done reads them: every law code, on the ground or
    not, arrives inside, on and outside their radius and before, at and after their timeout,
    gotos and holds before, at and past their end."""
    n = draw(st.integers(1, 12))
    def vec(shape, elements=VALUES):
        return draw(arrays(float, shape, elements=elements))
    timeout = np.where(draw(arrays(bool, n)), np.inf, np.abs(vec(n)))
    duration = np.where(draw(arrays(bool, n)), np.inf, np.abs(vec(n)))
    pos, carrot = vec((n, 3)), vec((n, 3))
    on_radius = np.linalg.norm(pos - carrot, axis=1)             # exactly on the radius
    radius = np.where(draw(arrays(bool, n)), on_radius, np.abs(vec(n)))
    at_tolerance = pos[:, 2] + draw(st.sampled_from([-1.0, 1.0])) * TAKEOFF_ALT_TOL_M
    target = np.where(draw(arrays(bool, n)), at_tolerance, vec(n))
    return (draw(st.sampled_from([0.0, 0.5, 3.0, 10.0])),                    # t_s
            draw(arrays(np.int64, n, elements=st.integers(0, 5))),          # law code
            pos, draw(arrays(bool, n)),                                     # pos, ground
            np.abs(vec(n)), np.abs(vec(n)), np.abs(vec(n)),                 # t_start, speed, len
            carrot, radius, target, duration, timeout)


@settings(max_examples=500, deadline=None)
@given(finishing_states())
def test_compiled_command_done_is_the_reference(state):
    _assert_twins(reference_done, compiled_done, state)
