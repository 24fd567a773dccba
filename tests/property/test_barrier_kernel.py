"""The compiled barrier kernel (gcs/kernels/barrier_numba.py) computes what the numpy reference
(gcs/core/barrier.py through gcs/core/drca.py) does, to 1e-9.

Random fleets, and fleets on a 0.5 m / 0.5 m/s lattice where vehicles coincide, segments touch
and vehicles hover exactly still; desired velocities that hover, cross and jam (so the liveness
bias, deadlock breaking and the corner solve all run); present and active masks, per-vehicle
d_sep, priorities, both turns, both decompositions, with and without the approach rate, both
neighbour searches.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from gcs.core import drca
from gcs.core.params import DrcaParams
from gcs.kernels import barrier_numba
from gcs.settings import DAEMON_DRCA
from tests.property.kernel_checks import assert_same, floats

PARAMS = (DrcaParams(**DAEMON_DRCA), DrcaParams(maneuver="barrier"),
          DrcaParams(maneuver="barrier", turn="right", barrier_approach_s=0.5),
          DrcaParams(maneuver="barrier", decomposition="body", barrier_margin_m=0.0,
                     barrier_lag_s=0.0),
          DrcaParams(**{**DAEMON_DRCA, "d_sep_m": 1.5, "hover_speed_m_s": 0.2,
                        "barrier_turn_deg": 90.0}))
@st.composite
def fleets(draw, lattice: bool):
    n = draw(st.integers(1, 14))
    if lattice:   # coincidences, touching segments, zero speeds, hovering intents
        pos = draw(arrays(float, (n, 2), elements=st.integers(-8, 8))) * 0.5
        vel = draw(arrays(float, (n, 2), elements=st.integers(-2, 2))) * 0.5
        intent = draw(arrays(float, (n, 2), elements=st.integers(-2, 2))) * 0.5
    else:   # packed (most invariants broken: the brake) or spread (most solves succeed)
        half_m = draw(st.sampled_from([5.0, 15.0]))
        pos = draw(arrays(float, (n, 2), elements=floats(-half_m, half_m)))
        vel = draw(arrays(float, (n, 2), elements=floats(-1.3, 1.3)))
        intent = draw(arrays(float, (n, 2), elements=floats(-1.3, 1.3)))
    u_d = draw(arrays(float, (n, 2), elements=floats(-8.0, 8.0)))
    masks = st.none() | arrays(bool, n)
    d_sep = draw(st.none() | arrays(float, n, elements=st.sampled_from([0.5, 1.0, 1.5])))
    priority = draw(st.none() | st.permutations(range(n)).map(np.array))
    return pos, vel, u_d, intent, draw(masks), draw(masks), d_sep, priority


def _check(fleet, params: DrcaParams, dense_max_n: int, gain_s: float = 1.0) -> None:
    pos, vel, u_d, intent, active, present, d_sep, priority = fleet
    kw = {"active": active, "present": present, "d_sep_m": d_sep, "vel_des_ne_m_s": intent,
          "gain_s": gain_s, "priority": priority}
    assert_same(drca.step(pos, vel, u_d, params, **kw),
                barrier_numba.step(pos, vel, u_d, params, dense_max_n=dense_max_n, **kw))


@settings(max_examples=400, deadline=None)
@given(fleets(lattice=False), st.sampled_from(PARAMS), st.sampled_from([0, 64]),
       st.sampled_from([0.25, 1.0]))
def test_barrier_kernel_matches_reference_on_random_fleets(fleet, params, dense_max_n, gain_s):
    _check(fleet, params, dense_max_n, gain_s)


ONE = np.zeros((1, 2))
HEAD_ON = np.array([[0.0, 0.0], [1.1, 0.0]])


@settings(max_examples=400, deadline=None)
@given(fleets(lattice=True), st.sampled_from(PARAMS), st.sampled_from([0, 64]))
@example((ONE, ONE, ONE, ONE, None, None, None, None), PARAMS[0], 0)            # N = 1
@example((HEAD_ON, np.array([[1.0, 0], [-1, 0]]), np.zeros((2, 2)),
          np.array([[1.0, 0], [-1, 0]]), None, None, None, None), PARAMS[0], 0)  # broken: brake
@example((np.zeros((3, 2)), np.array([[1.0, 0], [0, 0], [0, 0]]), np.ones((3, 2)),
          np.ones((3, 2)), np.array([True, False, True]), None, None, None),
         PARAMS[1], 0)                                     # coincident, one not cooperating
def test_barrier_kernel_matches_reference_on_lattice_fleets(fleet, params, dense_max_n):
    _check(fleet, params, dense_max_n)


@settings(max_examples=30, deadline=None)
@given(st.integers(65, 300), st.integers(0, 2**32 - 1), st.floats(1.5, 6.0))
def test_barrier_cell_list_matches_reference_on_crowds(n, seed, side_m):
    """More vehicles than the dense search takes, packed from about 0.3 to 4 per square gamma
    (gamma 9 m): jams, yields and corner solves by the dozen."""
    rng = np.random.default_rng(seed)
    pos = rng.uniform(0, side_m * np.sqrt(n), (n, 2))
    vel = rng.uniform(-1.2, 1.2, (n, 2)) * (rng.random((n, 1)) > 0.1)   # some hover exactly
    intent = rng.uniform(-1.2, 1.2, (n, 2)) * (rng.random((n, 1)) > 0.2)
    u_d = (intent - vel) / 1.0
    fleet = (pos, vel, u_d, intent, rng.random(n) > 0.1, rng.random(n) > 0.1,
             rng.uniform(0.5, 1.5, n), rng.permutation(n))
    _check(fleet, PARAMS[0], barrier_numba.DENSE_MAX_N)


def test_the_kernel_refuses_the_thesis_maneuver():
    """gcs.kernels.drca_step_for never hands it the thesis's maneuver; called with it, it says
    so instead of flying the barrier."""
    with pytest.raises(ValueError, match="maneuver='all_turn_left'"):
        barrier_numba.step(ONE, ONE, ONE, DrcaParams())
