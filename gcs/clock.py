"""The daemon's clock: monotonic seconds and sleeping until a deadline (injectable in tests).

The daemon reads :class:`LoopClock`: the running event loop's own time, which is also what
``asyncio.sleep`` and ``asyncio.timeout`` wait on, so every wait of the daemon (ticks, command
timeouts, heartbeats, start-up deadlines) runs on one time base. In production the loop's time
is ``time.monotonic``; on a virtual-time loop (tests/virtual/virtual_loop.py) all of it is
virtual at once: that loop is the fake clock (docs/daemon.md, *Virtual time*).
"""

from __future__ import annotations

import asyncio
import time
from typing import Protocol


class Clock(Protocol):
    def now_s(self) -> float: ...

    async def sleep_until(self, t_s: float) -> None: ...


class MonotonicClock:
    """time.monotonic and asyncio.sleep (for code that may read the clock off the loop)."""

    def now_s(self) -> float:
        return time.monotonic()

    async def sleep_until(self, t_s: float) -> None:
        await asyncio.sleep(max(0.0, t_s - time.monotonic()))


class LoopClock:
    """The event loop's time [s]: real (monotonic) normally, virtual on a virtual-time loop.

    Made inside the loop; ``now_s`` may then be called from any code on that loop's thread.
    """

    def __init__(self, loop: asyncio.AbstractEventLoop | None = None) -> None:
        self._loop = loop or asyncio.get_running_loop()

    def now_s(self) -> float:
        return self._loop.time()

    async def sleep_until(self, t_s: float) -> None:
        await asyncio.sleep(max(0.0, t_s - self._loop.time()))


class ScaledTimeLoop(asyncio.SelectorEventLoop):
    """An event loop whose time runs ``speedup`` times faster than ``time.monotonic`` (soak
    benchmarks: ``drca-gcs serve --speedup 10`` beside ``sitl-mock --speedup 10``).

    ``time()`` is ``t0 + speedup * (monotonic - t0)`` and every wait for a timer is shortened by
    the same factor, so the daemon's ticks, timeouts and heartbeats all run scaled at once (a
    50 Hz loop ticks 500 times a real second at 10). Real threads (Zenoh's) keep real time.
    """

    def __init__(self, speedup: float) -> None:
        super().__init__()
        if not speedup > 0:                       # NaN too
            self.close()
            raise ValueError(f"speedup must be > 0, got {speedup}")
        self.speedup = float(speedup)
        self._t0 = time.monotonic()
        selector = self._selector  # type: ignore[attr-defined]
        real_select = selector.select

        def select(timeout: float | None = None) -> list[tuple[object, int]]:
            ready: list[tuple[object, int]] = real_select(
                None if timeout is None else timeout / self.speedup)
            return ready

        selector.select = select

    def time(self) -> float:
        return self._t0 + (time.monotonic() - self._t0) * self.speedup
