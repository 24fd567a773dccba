"""Compiled kernels beside the numpy reference in gcs.core, and the choice between them.

gcs.core stays numpy and stdlib only; a kernel here implements a gcs.core function's exact
semantics and is chosen by a parameter (``DrcaParams.kernel``), never silently: if it cannot
run, one warning says why and the reference runs.
"""

from __future__ import annotations

import importlib
import logging

from gcs.core import drca
from gcs.core.command import DrcaStep
from gcs.core.params import DrcaParams

log = logging.getLogger(__name__)


def drca_step_for(params: DrcaParams) -> DrcaStep:
    """The ``drca.step`` implementation ``params.kernel`` names, compiled and ready to tick.

    "numba" falls back to the numpy reference, with one warning, when numba cannot be imported
    or the parameters need something the compiled kernel does not implement.
    """
    if params.kernel == "numpy":
        return drca.step
    try:
        drca_numba = importlib.import_module("gcs.kernels.drca_numba")
    except ImportError as exc:
        log.warning("drca.kernel 'numba' unavailable (%s): running the numpy kernel", exc)
        return drca.step
    missing = drca_numba.unsupported(params)
    if missing:
        log.warning("drca.kernel 'numba' does not implement %s: running the numpy kernel",
                    ", ".join(missing))
        return drca.step
    drca_numba.warm_up()
    return drca_numba.step
