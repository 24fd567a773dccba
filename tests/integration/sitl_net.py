"""Helpers for sitl_mock integration tests: free loopback ports, running servers."""

from __future__ import annotations

import asyncio
import contextlib
import random
import socket
from collections.abc import AsyncIterator, Callable
from typing import TypeVar

from sitl_mock.config import ServerConfig
from sitl_mock.server import SitlServer

T = TypeVar("T")
LOCALHOST = "127.0.0.1"


def free_udp_ports(n: int = 1) -> int:
    """First of n consecutive UDP ports free on 127.0.0.1 right now."""
    for _ in range(200):
        base = random.randint(20000, 60000 - n)
        socks = []
        try:
            for port in range(base, base + n):
                s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
                socks.append(s)
                s.bind((LOCALHOST, port))
            return base
        except OSError:
            continue
        finally:
            for s in socks:
                s.close()
    raise RuntimeError("no free UDP ports")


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
