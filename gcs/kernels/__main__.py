"""``python -m gcs.kernels``: compile every numba kernel into this version's cache (or load
it), so that no daemon start or first tick pays for compiling (docs/drca.md, "Cache and
warm-up")."""

from __future__ import annotations

import importlib
import time

from gcs.kernels import DRCA_KERNELS, TICK_KERNELS, cache_dir

if __name__ == "__main__":
    for name in (*DRCA_KERNELS, *TICK_KERNELS):
        t0 = time.perf_counter()
        importlib.import_module(f"gcs.kernels.{name}").warm_up()
        print(f"gcs.kernels.{name}: ready in {time.perf_counter() - t0:.1f} s")
    print(f"cache: {cache_dir()}")
