"""The compiled DRCA kernel (gcs/kernels/drca_numba.py) computes what the numpy reference does.

Random fleets, and fleets on a 0.5 m / 0.5 m/s lattice where vehicles coincide, sit exactly gamma
or d_sep apart and hover exactly still; present and active masks (all inactive, none present),
per-vehicle d_sep, both turns and both decompositions, both neighbour searches of the kernel.
"""

from __future__ import annotations

import numpy as np
from hypothesis import example, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from gcs.core import drca
from gcs.core.params import DrcaParams
from gcs.kernels import drca_numba
from tests.property.kernel_checks import assert_same, floats

PARAMS = (DrcaParams(), DrcaParams(turn="right"), DrcaParams(decomposition="body"),
          DrcaParams(eps_m_s=0.4, d_sep_m=1.5, gamma_m=8.0, hover_speed_m_s=0.2))
@st.composite
def fleets(draw, lattice: bool):
    n = draw(st.integers(1, 14))
    if lattice:   # exact coincidences, distances of exactly gamma (6 m) and d_sep, zero speeds
        pos = draw(arrays(float, (n, 2), elements=st.integers(-16, 16))) * 0.5
        vel = draw(arrays(float, (n, 2), elements=st.integers(-3, 3))) * 0.5
    else:
        pos = draw(arrays(float, (n, 2), elements=floats(-9.0, 9.0)))
        vel = draw(arrays(float, (n, 2), elements=floats(-1.6, 1.6)))
    u_d = draw(arrays(float, (n, 2), elements=floats(-12.0, 12.0)))
    masks = st.none() | arrays(bool, n)
    d_sep = draw(st.none() | arrays(float, n, elements=st.sampled_from([0.5, 1.0, 1.5])))
    return pos, vel, u_d, draw(masks), draw(masks), d_sep


def _check(fleet, params: DrcaParams, dense_max_n: int) -> None:
    pos, vel, u_d, active, present, d_sep = fleet
    kw = {"active": active, "present": present, "d_sep_m": d_sep}
    assert_same(drca.step(pos, vel, u_d, params, **kw),
                drca_numba.step(pos, vel, u_d, params, dense_max_n=dense_max_n, **kw))


@settings(max_examples=400, deadline=None)
@given(fleets(lattice=False), st.sampled_from(PARAMS), st.sampled_from([0, 64]))
def test_kernel_matches_reference_on_random_fleets(fleet, params, dense_max_n):
    _check(fleet, params, dense_max_n)


ONE = np.zeros((1, 2))
TWO_AT_GAMMA = np.array([[0.0, 0.0], [6.0, 0.0]])


@settings(max_examples=400, deadline=None)
@given(fleets(lattice=True), st.sampled_from(PARAMS), st.sampled_from([0, 64]))
@example((ONE, ONE, ONE, None, None, None), PARAMS[0], 0)                       # N = 1
@example((TWO_AT_GAMMA, np.array([[1.0, 0], [-1, 0]]), np.zeros((2, 2)), None, None, None),
         PARAMS[0], 0)                                                          # exactly gamma
@example((np.array([[-1.0, 1.5], [-1.5, -1.5]]), np.array([[0.5, 0], [0.5, 0.5]]),
          np.zeros((2, 2)), None, None, np.array([0.5, 0.5])),
         PARAMS[0], 0)          # passing exactly d_sep apart: the cone's edge (hypothesis found it)
@example((np.zeros((3, 2)), np.array([[1.0, 0], [0, 0], [0, 0]]), np.ones((3, 2)),
          np.zeros(3, bool), None, None), PARAMS[0], 0)                         # coincident,
def test_kernel_matches_reference_on_lattice_fleets(fleet, params, dense_max_n):  # inactive
    _check(fleet, params, dense_max_n)


@settings(max_examples=30, deadline=None)
@given(st.integers(65, 400), st.integers(0, 2**32 - 1), st.floats(2.0, 30.0))
def test_cell_list_matches_reference_on_crowds(n, seed, side_m):
    """More vehicles than the dense search takes, packed from 0.3 to 4 per gamma-square."""
    rng = np.random.default_rng(seed)
    pos = rng.uniform(0, side_m * np.sqrt(n) / 3, (n, 2))
    vel = rng.uniform(-1.5, 1.5, (n, 2)) * (rng.random((n, 1)) > 0.1)   # some hover exactly
    u_d = rng.normal(0, 3, (n, 2))
    fleet = (pos, vel, u_d, rng.random(n) > 0.1, rng.random(n) > 0.1, rng.uniform(0.5, 1.5, n))
    _check(fleet, PARAMS[0], drca_numba.DENSE_MAX_N)
