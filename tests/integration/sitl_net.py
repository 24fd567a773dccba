"""Helpers for sitl_mock integration tests: free loopback ports, running servers."""

from __future__ import annotations

import asyncio
import contextlib
from collections.abc import AsyncIterator, Callable
from typing import TypeVar

from sitl_mock.config import ServerConfig
from sitl_mock.server import SitlServer

T = TypeVar("T")
LOCALHOST = "127.0.0.1"
#: sitl-mock flags for tests whose point is not PX4's start-up: the realistic PX4 is ready to arm
#: after 1.5 s instead of 5.4-7.5 s; everything else (streams, frames, velocity response, land
#: detector) stays realistic. test_daemon.py and test_sitl_realism.py keep the measured start-up.
FAST_READY = ("--ekf-warmup-s", "1.5")


@contextlib.asynccontextmanager
async def running(cfg: ServerConfig) -> AsyncIterator[SitlServer]:
    """A SitlServer bound and ticking for the duration of the block."""
    async with SitlServer(cfg) as server:
        yield server


async def wait_for(stream: AsyncIterator[T], pred: Callable[[T], bool], timeout_s: float) -> T:
    """First item of an async generator satisfying pred, within timeout_s; closes the stream."""
    try:
        async with asyncio.timeout(timeout_s):
            async for item in stream:
                if pred(item):
                    return item
    finally:
        await stream.aclose()  # type: ignore[attr-defined]
    raise AssertionError("stream ended")
