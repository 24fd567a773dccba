"""drca-gcs preflight against sitl-mock: a good frame passes, a wrong one is named."""

from __future__ import annotations

import pytest

from gcs.commands.preflight import _run
from gcs.io.ports import free_udp_port
from gcs.settings import MocapSettings, Settings, VehicleSettings
from gcs.sim.networked import sitl_mock
from tests.integration.sitl_net import FAST_READY

pytestmark = [pytest.mark.integration, pytest.mark.asyncio, pytest.mark.timeout(90)]


async def _preflight(tmp_path, sitl_args=(), rotation=None):
    mission = tmp_path / "m.mission"
    mission.write_text("vehicle 1, start => (0, 0);\ntakeoff 1, alt => 1;\nland 1;\n")
    port = free_udp_port()
    mocap = MocapSettings(listen=f"127.0.0.1:{port}")
    if rotation is not None:
        mocap = MocapSettings(listen=f"127.0.0.1:{port}", rotation=rotation)
    async with sitl_mock(mission, port, (*FAST_READY, *sitl_args)) as ports:
        settings = Settings(vehicles=(VehicleSettings(1, f"udpout:127.0.0.1:{ports[1]}"),),
                            mocap=mocap, log_dir=tmp_path)
        return await _run(settings, list(settings.vehicles))


async def test_good_frames_pass(tmp_path):
    results = await _preflight(tmp_path)
    assert [(r.leg, r.ok) for r in results] == [("north", True), ("east", True)], results
    assert results[0].moved_ne_m[0] > 0.2 and abs(results[0].moved_ne_m[1]) < 0.1


async def test_wrong_mocap_rotation_is_caught(tmp_path):
    identity = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, -1.0))   # forgot ENU -> NED swap
    results = await _preflight(tmp_path, rotation=identity)
    assert not any(r.ok for r in results)
    assert "deg off" in results[0].reason and "mocap.rotation" in results[0].reason


async def test_self_velocity_bug_is_caught(tmp_path):
    results = await _preflight(tmp_path, sitl_args=["--velocity-bug", "1:negate"])
    assert not any(r.ok for r in results)
    assert all("self-velocity" in r.reason for r in results)
