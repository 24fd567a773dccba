"""Compiled kernels beside their numpy references, and the choice between them.

gcs.core stays numpy and stdlib only; a DRCA kernel here implements a gcs.core function's exact
semantics and is chosen by a parameter (``DrcaParams.kernel``), never silently: if it cannot
run, one warning says why and the reference runs. The setpoint kernel (setpoint_numba: what
drca_common.setpoint_frames encodes, and the sends) is the daemon's only send path for unsigned
velocity setpoints. Compiled code is cached in a directory of its own per version of this
package's kernel sources (:func:`cache_dir`), under ``$NUMBA_CACHE_DIR`` or by default
``$XDG_CACHE_HOME/drca-gcs/numba`` (``~/.cache/drca-gcs/numba``); ``python -m gcs.kernels`` fills
it.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import importlib
import logging
import os
import sys
from collections.abc import Callable
from importlib import metadata
from pathlib import Path
from typing import Generic, TypeVar

from gcs.core import command, drca
from gcs.core.command import DrcaStep, RunPath
from gcs.core.params import DrcaParams
from gcs.mission import executor
from gcs.mission.executor import ExecutorKernels

log = logging.getLogger(__name__)
T = TypeVar("T")


#: The kernels of the daemon's tick besides DRCA's (gcs/kernels/<name>.py), and DRCA's.
TICK_KERNELS = ("setpoint_numba", "fusion_numba", "frames_numba", "bias_numba", "guidance_numba",
                "command_numba", "mocap_numba")
DRCA_KERNELS = ("drca_numba", "barrier_numba")


def cache_root() -> Path:
    """Where every version's compiled code lives: ``$NUMBA_CACHE_DIR`` as the environment gave
    it (a process this one started inherits this version's directory: its parent), else
    ``$XDG_CACHE_HOME/drca-gcs/numba``."""
    given = os.environ.get("NUMBA_CACHE_DIR")
    if given:
        path = Path(given)
        return path.parent if path.name == sources_digest() else path
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "drca-gcs" / "numba"


@functools.cache
def sources_digest(directory: Path = Path(__file__).parent) -> str:
    """16 hex digits over this package's kernel sources and numba's version. numba revalidates
    a cached function against its own file only, not the files of the functions it calls
    (barrier_numba's kernel compiles pairs_numba's search into itself): a cache directory per
    digest is never stale."""
    try:
        version = metadata.version("numba")
    except metadata.PackageNotFoundError:
        version = "none"
    h = hashlib.sha256(version.encode())
    for src in sorted(directory.glob("*.py")):
        h.update(src.name.encode() + b"\0" + src.read_bytes())
    return h.hexdigest()[:16]


def cache_dir() -> Path:
    """This version's cache: ``cache_root() / sources_digest()``."""
    return cache_root() / sources_digest()


# Before any kernel module compiles (numba reads the variable when it is imported, and its
# config when a cached function is declared): where compiled code is cached.
os.environ["NUMBA_CACHE_DIR"] = str(cache_dir())
if "numba.core.config" in sys.modules:
    sys.modules["numba.core.config"].CACHE_DIR = os.environ["NUMBA_CACHE_DIR"]


class LastParams(Generic[T]):
    """``fn(params, *args)`` remembered for the last params object and args it was called with.

    A tick calls its kernel with the same (frozen) DrcaParams every time; an ``lru_cache`` hashes
    its ~40 fields on every call, which cost 8 us a call in the daemon's tick (cold caches)
    against 0.1 us for this identity test."""

    def __init__(self, fn: Callable[..., T]) -> None:
        self._fn = fn
        self._last: tuple[DrcaParams, tuple[object, ...], T] | None = None
        """(params, args, value), replaced whole (a thread reads one entry or the other)."""
        functools.update_wrapper(self, fn)

    def __call__(self, params: DrcaParams, *args: object) -> T:
        last = self._last
        if last is not None and last[0] is params and last[1] == args:
            return last[2]
        value = self._fn(params, *args)
        self._last = (params, args, value)
        return value


def unsupported_fields(params: DrcaParams, implemented: frozenset[str]) -> tuple[str, ...]:
    """``name=value`` of each DrcaParams field set away from its default that is not in
    ``implemented`` (a kernel's fields)."""
    default = type(params)()
    return tuple(f"{f.name}={getattr(params, f.name)!r}" for f in dataclasses.fields(params)
                 if f.name not in implemented
                 and getattr(params, f.name) != getattr(default, f.name))


def warm_up_tick() -> None:
    """Compile (or load) the kernels of the daemon's tick besides DRCA's (the setpoint sends,
    and the fusion, frame transforms, velocity bias, guidance, fused command path and mocap
    ingest that ``kernel = "numba"`` selects): before any link is open (gcs.app.open_adapters), as
    ``drca_step_for`` compiles DRCA's."""
    for name in TICK_KERNELS:
        importlib.import_module(f"gcs.kernels.{name}").warm_up()


def executor_kernels_for(params: DrcaParams) -> ExecutorKernels:
    """The mission executor's guidance law and command-completion test ``params.kernel``
    names: the numpy references, or (numba) gcs/kernels/guidance_numba.py's, compiled and
    ready to tick."""
    if params.kernel == "numpy":
        return executor.NUMPY_KERNELS
    from gcs.kernels import guidance_numba
    guidance_numba.warm_up()
    return guidance_numba.KERNELS


def run_path_for(params: DrcaParams) -> RunPath:
    """The ``command.run_path`` implementation ``params.kernel`` names: the reference, or
    (numba) gcs/kernels/command_numba.py's, which fuses the velocity path around the barrier
    kernel and is the reference for everything else."""
    if params.kernel == "numpy":
        return command.run_path
    try:
        from gcs.kernels import command_numba
    except ImportError:             # drca_step_for has warned: the reference runs
        return command.run_path
    command_numba.warm_up()
    run: RunPath = command_numba.run_path
    return run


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
