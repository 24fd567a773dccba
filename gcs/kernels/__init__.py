"""Compiled kernels beside their numpy references, and the choice between them.

gcs.core stays numpy and stdlib only; a DRCA kernel here implements a gcs.core function's exact
semantics and is chosen by a parameter (``DrcaParams.kernel``), never silently: if it cannot
run, one warning says why and the reference runs. The setpoint kernel (setpoint_numba: what
drca_common.setpoint_frames encodes, and the sends) is the daemon's only send path for unsigned
velocity setpoints. Compiled code is cached in
``$NUMBA_CACHE_DIR``, by default ``$XDG_CACHE_HOME/drca-gcs/numba`` (``~/.cache/drca-gcs/numba``);
``python -m gcs.kernels`` fills it.
"""

from __future__ import annotations

import dataclasses
import importlib
import logging
import os

from gcs.core import drca
from gcs.core.command import DrcaStep
from gcs.core.params import DrcaParams
from gcs.mission import executor
from gcs.mission.executor import ExecutorKernels

log = logging.getLogger(__name__)


def _default_cache_dir() -> str:
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return os.path.join(base, "drca-gcs", "numba")


# Before any kernel module imports numba, which reads it once: where compiled code is cached.
os.environ.setdefault("NUMBA_CACHE_DIR", _default_cache_dir())


def unsupported_fields(params: DrcaParams, implemented: frozenset[str]) -> tuple[str, ...]:
    """``name=value`` of each DrcaParams field set away from its default that is not in
    ``implemented`` (a kernel's fields)."""
    default = type(params)()
    return tuple(f"{f.name}={getattr(params, f.name)!r}" for f in dataclasses.fields(params)
                 if f.name not in implemented
                 and getattr(params, f.name) != getattr(default, f.name))


def warm_up_tick() -> None:
    """Compile (or load) the kernels of the daemon's tick besides DRCA's (the setpoint sends,
    and the fusion, frame transforms, velocity bias and guidance that ``kernel = "numba"``
    selects): before any link is open (gcs.app.open_adapters), as ``drca_step_for`` compiles
    DRCA's."""
    from gcs.kernels import bias_numba, frames_numba, fusion_numba, guidance_numba, setpoint_numba
    for kernel in (setpoint_numba, fusion_numba, frames_numba, bias_numba, guidance_numba):
        kernel.warm_up()


def executor_kernels_for(params: DrcaParams) -> ExecutorKernels:
    """The mission executor's guidance law and command-completion test ``params.kernel``
    names: the numpy references, or (numba) gcs/kernels/guidance_numba.py's, compiled and
    ready to tick."""
    if params.kernel == "numpy":
        return executor.NUMPY_KERNELS
    from gcs.kernels import guidance_numba
    guidance_numba.warm_up()
    return guidance_numba.KERNELS


def drca_step_for(params: DrcaParams) -> DrcaStep:
    """The ``drca.step`` implementation ``params.kernel`` names, compiled and ready to tick.

    "numba" compiles the thesis's maneuver (gcs/kernels/drca_numba.py) or the barrier
    (gcs/kernels/barrier_numba.py); it falls back to the numpy reference, with one warning, when
    numba cannot be imported or the parameters need something the compiled kernel does not
    implement.
    """
    if params.kernel == "numpy":
        return drca.step
    name = "barrier_numba" if params.maneuver == "barrier" else "drca_numba"
    try:
        kernel = importlib.import_module(f"gcs.kernels.{name}")
    except ImportError as exc:
        log.warning("drca.kernel 'numba' unavailable (%s): running the numpy kernel", exc)
        return drca.step
    missing = kernel.unsupported(params)
    if missing:
        log.warning("drca.kernel 'numba' does not implement %s: running the numpy kernel",
                    ", ".join(missing))
        return drca.step
    kernel.warm_up()
    step: DrcaStep = kernel.step
    return step
