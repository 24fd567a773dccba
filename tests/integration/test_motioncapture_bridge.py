"""libmotioncapture in its subprocess bridge ("mock" system), feeding the daemon's receiver."""

from __future__ import annotations

import asyncio

import numpy as np
import pytest

from gcs.io.mocap import MocapReceiver, MocapTracker
from gcs.io.motioncapture_bridge import body_id, start_bridge
from gcs.settings import MocapSettings

pytestmark = [pytest.mark.integration, pytest.mark.timeout(60)]


def test_body_names_map_to_ids():
    assert body_id("cf7", {}) == 7 and body_id("drone12", {}) == 12
    assert body_id("wand", {}) is None and body_id("wand", {"wand": 40}) == 40


@pytest.mark.asyncio
async def test_mock_system_through_the_bridge_lands_in_ned():
    settings = MocapSettings(source="motioncapture", type="mock", listen="127.0.0.1:0",
                             options={"rate": "100", "rigid_bodies":
                                      "cf1(1.0,2.0,0.5,1,0,0,0);cf2(0,-3,1,1,0,0,0)"})
    loop = asyncio.get_running_loop()
    tracker = MocapTracker([1, 2], settings, loop.time)
    async with MocapReceiver(tracker, settings.listen) as receiver:
        async with start_bridge(settings, receiver.port):
            for _ in range(100):
                await asyncio.sleep(0.05)
                if tracker.stats.frames >= 20:
                    break
    assert tracker.stats.frames >= 20 and tracker.stats.bad_datagrams == 0
    np.testing.assert_allclose(tracker.filter.pos_m, [[2.0, 1.0, -0.5], [-3.0, 0.0, -1.0]],
                               atol=1e-6)   # ENU (x east, y north, z up) -> NED
    np.testing.assert_allclose(tracker.filter.vel_m_s, 0.0, atol=1e-6)
