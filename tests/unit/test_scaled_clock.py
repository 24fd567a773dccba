"""ScaledTimeLoop: the soak benchmark's clock runs X times faster, waits included."""

from __future__ import annotations

import asyncio
import time

import pytest

from gcs.clock import LoopClock, ScaledTimeLoop


def test_sleeps_and_the_loop_clock_run_scaled():
    async def body() -> tuple[float, float]:
        clock = LoopClock()
        t0_loop, t0_real = clock.now_s(), time.monotonic()
        for _ in range(10):                      # 10 ticks of 20 ms loop time
            await asyncio.sleep(0.02)
        return clock.now_s() - t0_loop, time.monotonic() - t0_real

    with asyncio.Runner(loop_factory=lambda: ScaledTimeLoop(10.0)) as runner:
        loop_s, real_s = runner.run(body())
    assert loop_s >= 0.2                          # every sleep waited its full loop time
    assert loop_s == pytest.approx(10.0 * real_s, rel=1e-3)   # read one after the other
    assert real_s < 0.2 * 0.5                     # and a tenth of it in real time (+ slack)


def test_a_timeout_is_scaled_too():
    async def body() -> float:
        t0 = time.monotonic()
        with pytest.raises(TimeoutError):
            async with asyncio.timeout(1.0):
                await asyncio.Event().wait()
        return time.monotonic() - t0

    with asyncio.Runner(loop_factory=lambda: ScaledTimeLoop(20.0)) as runner:
        real_s = runner.run(body())
    assert 0.05 - 1e-3 <= real_s < 0.5


@pytest.mark.parametrize("speedup", [0.0, -1.0, float("nan")])
def test_a_speedup_must_be_positive(speedup):
    with pytest.raises(ValueError, match="speedup"):
        ScaledTimeLoop(speedup)
