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
