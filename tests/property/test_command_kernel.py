"""The fused velocity path (gcs/kernels/command_numba.py) returns what the reference
``gcs.core.command.run_path`` returns around the same barrier kernel, to the bit: every array of
the CommandOutput and of its DrcaResult, on the barrier kernel's fleets lifted to 3-D, with
geofences that bind, and the reference's own error for the inputs it refuses."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from gcs.core import command, drca
from gcs.core.params import DrcaParams, Geofence
from gcs.kernels import barrier_numba, command_numba
from tests.property.kernel_checks import floats
from tests.property.test_barrier_kernel import PARAMS, fleets

FENCES = (None, Geofence(-4.0, 4.0, -3.0, 6.0, 1.0), Geofence(-1.0, 1.0, -1.0, 1.0, 0.0))


def _assert_identical(ref: command.CommandOutput, out: command.CommandOutput) -> None:
    for f in dataclasses.fields(ref):
        a, b = getattr(ref, f.name), getattr(out, f.name)
        if isinstance(a, drca.DrcaResult):
            for g in dataclasses.fields(a):
                np.testing.assert_array_equal(getattr(b, g.name), getattr(a, g.name),
                                              err_msg=f"drca.{g.name}")
                assert np.asarray(getattr(b, g.name)).dtype == np.asarray(getattr(a, g.name)).dtype
        else:
            np.testing.assert_array_equal(b, a, err_msg=f.name)


@st.composite
def fleets_3d(draw, lattice: bool):
    pos, vel, _u_d, intent, active, present, d_sep, priority = draw(fleets(lattice))
    n = len(pos)
    alt = arrays(float, (n, 1), elements=floats(-3.0, 0.0))
    climb = arrays(float, (n, 1), elements=floats(-0.5, 0.5))
    return (np.hstack((pos, draw(alt))), np.hstack((vel, draw(climb))),
            np.hstack((intent, draw(climb))), active, present, d_sep, priority)


def _both(fleet, params: DrcaParams) -> tuple[command.CommandOutput, command.CommandOutput]:
    pos, vel, v_des, active, present, d_sep, priority = fleet
    kw = {"active": active, "present": present, "d_sep_m": d_sep, "priority": priority,
          "drca_step": barrier_numba.step}
    return (command.run_path("velocity", pos, vel, v_des, params, **kw),
            command_numba.run_path("velocity", pos, vel, v_des, params, **kw))


@settings(max_examples=300, deadline=None)
@given(st.booleans().flatmap(fleets_3d), st.sampled_from(PARAMS), st.sampled_from(FENCES))
def test_fused_path_is_the_reference_path_to_the_bit(fleet, params, fence):
    _assert_identical(*_both(fleet, dataclasses.replace(params, geofence=fence)))


@pytest.mark.parametrize("where", ["pos", "vel", "v_des"])
@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_refused_inputs_raise_the_reference_error(where, bad):
    pos = np.array([[0.0, 0.0, -1.0], [2.0, 0.0, -1.0]])
    arrays_ = {"pos": pos, "vel": np.zeros((2, 3)), "v_des": np.ones((2, 3))}
    arrays_[where] = arrays_[where].copy()
    arrays_[where][1, 1] = bad
    params = PARAMS[0]
    with pytest.raises(ValueError) as ref:
        command.run_path("velocity", arrays_["pos"], arrays_["vel"], arrays_["v_des"], params,
                         drca_step=barrier_numba.step)
    with pytest.raises(ValueError) as out:
        command_numba.run_path("velocity", arrays_["pos"], arrays_["vel"], arrays_["v_des"],
                               params, drca_step=barrier_numba.step)
    assert str(out.value) == str(ref.value)


def test_other_paths_and_kernels_are_the_reference():
    pos = np.array([[0.0, 0.0, -1.0], [1.5, 0.2, -1.0], [9.0, 0.0, -1.0]])
    vel = np.array([[1.0, 0.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
    barrier, thesis = PARAMS[0], DrcaParams()
    for path, params, step in (("acceleration", barrier, barrier_numba.step),
                               ("velocity", barrier, drca.step),
                               ("velocity", thesis, drca.step)):
        _assert_identical(command.run_path(path, pos, vel, vel, params, drca_step=step),
                          command_numba.run_path(path, pos, vel, vel, params, drca_step=step))
