"""Choosing the DRCA kernel: DrcaParams.kernel, the numpy fallback, and the kernel's own checks."""

from __future__ import annotations

import logging
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from gcs import kernels
from gcs.core import drca
from gcs.core.params import DrcaParams, ParamError
from gcs.kernels import barrier_numba, drca_numba, drca_step_for
from gcs.settings import DAEMON_DRCA


def test_kernel_parameter_selects_the_implementation():
    assert drca_step_for(DrcaParams()) is drca.step
    assert drca_step_for(DrcaParams(kernel="numba")) is drca_numba.step
    assert drca_step_for(DrcaParams(**DAEMON_DRCA)) is drca.step
    assert drca_step_for(DrcaParams(**DAEMON_DRCA, kernel="numba")) is barrier_numba.step


def test_unknown_kernel_is_a_param_error_naming_it():
    with pytest.raises(ParamError, match=r"kernel: must be one of \('numpy', 'numba'\)"):
        DrcaParams(kernel="cuda")


def test_without_numba_the_numpy_kernel_runs_with_one_warning(monkeypatch, caplog):
    monkeypatch.setitem(sys.modules, "gcs.kernels.drca_numba", None)   # import fails
    with caplog.at_level(logging.WARNING, logger="gcs.kernels"):
        assert drca_step_for(DrcaParams(kernel="numba")) is drca.step
    [record] = caplog.records
    assert "drca.kernel 'numba' unavailable" in record.getMessage()
    assert "running the numpy kernel" in record.getMessage()


def test_parameters_the_kernel_lacks_fall_back_to_numpy(caplog):
    """The thesis's kernel implements none of the barrier's fields: the thesis's maneuver with
    one of them set runs the reference, warned; called directly, the kernel refuses them."""
    assert drca_step_for(DrcaParams(kernel="numba")) is drca_numba.step   # default: compiled
    params = DrcaParams(kernel="numba", barrier_lag_s=0.5)
    with caplog.at_level(logging.WARNING, logger="gcs.kernels"):
        assert drca_step_for(params) is drca.step
    assert "does not implement barrier_lag_s=0.5" in caplog.text
    with pytest.raises(ValueError, match="does not implement maneuver='barrier'"):
        drca_numba.step(np.zeros((1, 2)), np.zeros((1, 2)), np.zeros((1, 2)),
                        DrcaParams(maneuver="barrier"))


def test_kernel_rejects_masks_of_the_wrong_shape_and_non_finite_input():
    z = np.zeros((3, 2))
    with pytest.raises(ValueError, match=r"present must have shape \(3,\), got \(2,\)"):
        drca_numba.step(z, z, z, DrcaParams(), present=np.ones(2, bool))
    with pytest.raises(ValueError, match=r"d_sep_m must have shape \(3,\), got \(3, 1\)"):
        drca_numba.step(z, z, z, DrcaParams(), d_sep_m=np.ones((3, 1)))
    with pytest.raises(ValueError, match="u_d_ne_m_s2 must be finite"):
        drca_numba.step(z, z, np.full((3, 2), np.inf), DrcaParams())


def test_barrier_kernel_rejects_masks_of_the_wrong_shape_and_non_finite_input():
    z, params = np.zeros((3, 2)), DrcaParams(**DAEMON_DRCA)
    with pytest.raises(ValueError, match=r"priority must have shape \(3,\), got \(4,\)"):
        barrier_numba.step(z, z, z, params, priority=np.arange(4))
    with pytest.raises(ValueError, match=r"active must have shape \(3,\), got \(1,\)"):
        barrier_numba.step(z, z, z, params, active=np.ones(1, bool))
    with pytest.raises(ValueError, match="vel_ne_m_s must be finite"):
        barrier_numba.step(z, np.full((3, 2), np.nan), z, params)


def test_kernel_takes_strided_and_integer_input_and_leaves_it_alone():
    pos = np.array([[-2, 0, -1], [2, 0, -1]])             # ints, (N, 3) sliced below
    vel = np.array([[1.0, 0.0, 0.0], [-1.0, 0.0, 0.0]])
    before = vel.copy()
    res = drca_numba.step(pos[:, :2], vel[:, :2], np.zeros((2, 2)), DrcaParams())
    ref = drca.step(pos[:, :2], vel[:, :2], np.zeros((2, 2)), DrcaParams())
    np.testing.assert_array_equal(res.u_ne_m_s2, ref.u_ne_m_s2)
    np.testing.assert_array_equal(vel, before)
    assert list(res.mode) == [drca.MODE_MANEUVER] * 2


def test_the_compiled_code_cache_is_one_directory_per_version_of_the_kernel_sources(tmp_path):
    """numba checks a cached kernel against its own file only; barrier_numba's kernel has
    pairs_numba's search compiled into it, so an edit there must move the cache."""
    copy = tmp_path / "src"
    shutil.copytree(Path(kernels.__file__).parent, copy,
                    ignore=shutil.ignore_patterns("__pycache__"))
    before = kernels.sources_digest(copy)
    assert before == kernels.sources_digest(Path(kernels.__file__).parent)
    pairs = copy / "pairs_numba.py"
    pairs.write_text(pairs.read_text() + "\n# edited\n")
    kernels.sources_digest.cache_clear()
    assert kernels.sources_digest(copy) != before
    # a process started with $NUMBA_CACHE_DIR, and one it starts (which inherits this
    # version's directory), both cache in <root>/<digest>
    show = ("import os, subprocess, sys, gcs.kernels, numba; print(numba.config.CACHE_DIR); "
            "print(subprocess.run([sys.executable, '-c', 'import gcs.kernels, numba; "
            "print(numba.config.CACHE_DIR)'], capture_output=True, text=True).stdout, end='')")
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "root")}
    out = subprocess.run([sys.executable, "-c", show], env=env, capture_output=True, text=True,
                         check=True).stdout.split()
    assert out == [str(tmp_path / "root" / kernels.sources_digest())] * 2


def test_last_params_recomputes_for_another_params_object_or_argument():
    calls = []

    @kernels.LastParams
    def scaled(params, gain):
        calls.append((params, gain))
        return params.d_sep_m * gain

    a, b = DrcaParams(), DrcaParams(d_sep_m=2.0)
    assert [scaled(a, 1.0), scaled(a, 1.0), scaled(a, 3.0), scaled(b, 3.0), scaled(a, 3.0)] \
        == [1.0, 1.0, 3.0, 6.0, 3.0]         # DrcaParams().d_sep_m is 1.0
    assert len(calls) == 4 and scaled.__name__ == "scaled"
