"""The fake clock of the daemon's tests: an asyncio event loop whose time is virtual.

``VirtualTimeLoop.time()`` starts at 0 and moves only when the loop has nothing to run: where a
real loop would block in ``select`` until its next timer, this one polls (timeout 0) and, if
nothing arrived, jumps its clock to that timer. Every ``asyncio.sleep``, ``asyncio.timeout``,
``call_later`` and :class:`gcs.clock.LoopClock` reading is then virtual at once, and work done
between two waits takes no virtual time at all (a tick can never overrun).

The in-memory transport (gcs/io/mavlink/memory.py) delivers with ``call_soon``, so it never
needs real time; a real socket is still polled on every turn, and while the loop waits for I/O
with no timer it sleeps 1 ms of real time per turn (nothing in these tests does).

Written here rather than taken from PyPI's ``looptime`` (the same idea): looptime 0.9's pytest
plugin loads itself into every pytest run of the environment and, on Python 3.11, makes
``policy.get_event_loop()`` create an event loop for every synchronous test that is never
closed; with ``filterwarnings = error`` that fails an unrelated test at random (docs/daemon.md).
"""

from __future__ import annotations

import asyncio
import functools
import selectors
from collections.abc import Callable, Coroutine
from typing import Any, ParamSpec, TypeVar

P = ParamSpec("P")
T = TypeVar("T")

IDLE_POLL_S = 0.001
"""Real seconds a loop with no timer waits for I/O per turn."""


class VirtualTimeLoop(asyncio.SelectorEventLoop):
    """A selector event loop on a virtual clock [s, from 0]."""

    def __init__(self) -> None:
        super().__init__()
        self.virtual_now_s = 0.0
        self.jumps = 0
        """How often the clock jumped to the next timer."""
        selector: selectors.BaseSelector = self._selector  # type: ignore[attr-defined]
        real_select = selector.select

        def select(timeout: float | None = None) -> list[tuple[Any, int]]:
            ready = real_select(0)
            if ready or timeout == 0:
                return ready
            if timeout is None:                       # no timer: only I/O can wake us
                return real_select(IDLE_POLL_S)
            self.virtual_now_s += timeout             # nothing to do until the next timer
            self.jumps += 1
            return ready

        selector.select = select  # type: ignore[method-assign]

    def time(self) -> float:
        return self.virtual_now_s


def virtual_time(test: Callable[P, Coroutine[Any, Any, T]]) -> Callable[P, T]:
    """An async test run to completion on a fresh VirtualTimeLoop (closed afterwards).

    A plain decorator rather than pytest-asyncio's loop machinery, whose loop policy and
    factories are session-wide: the loop is this test's alone.
    """
    @functools.wraps(test)
    def run(*args: P.args, **kwargs: P.kwargs) -> T:
        with asyncio.Runner(loop_factory=VirtualTimeLoop) as runner:
            return runner.run(test(*args, **kwargs))

    return run
