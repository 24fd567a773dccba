"""Child processes the ground station starts (sitl-mock, the mocap bridge, a dashboard)."""

from __future__ import annotations

import asyncio


async def terminate(proc: asyncio.subprocess.Process, timeout_s: float = 5.0) -> None:
    """SIGTERM, wait up to ``timeout_s``, then SIGKILL; always reaps the child."""
    if proc.returncode is not None:
        return
    proc.terminate()
    try:
        async with asyncio.timeout(timeout_s):
            await proc.wait()
    except TimeoutError:
        proc.kill()
        await proc.wait()
