"""``python -m gcs.kernels``: compile every numba kernel into the cache (or load it), so that
no daemon start or first tick pays for compiling (docs/drca.md, "Cache and warm-up")."""

from __future__ import annotations

import time

from gcs.kernels import barrier_numba, drca_numba, fusion_numba, guidance_numba, setpoint_numba

if __name__ == "__main__":
    for kernel in (drca_numba, barrier_numba, fusion_numba, guidance_numba, setpoint_numba):
        t0 = time.perf_counter()
        kernel.warm_up()
        print(f"{kernel.__name__}: ready in {time.perf_counter() - t0:.1f} s")
