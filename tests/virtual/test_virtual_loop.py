"""The fake clock (VirtualTimeLoop) and the in-memory transport, on their own."""

from __future__ import annotations

import asyncio
import time

import pytest
from pymavlink.dialects.v20 import common as mav

from drca_common.mavlink_codec import Codec
from gcs.clock import LoopClock
from gcs.io.mavlink.link import VehicleLink
from gcs.io.mavlink.memory import MemoryNetwork
from gcs.io.mavlink.transport import Transports
from gcs.settings import VehicleSettings
from tests.virtual.virtual_loop import VirtualTimeLoop, virtual_time

ENDPOINT = "udpout:127.0.0.1:14601"


@virtual_time
async def test_waits_are_virtual_and_exact_and_work_takes_no_time():
    loop, wall0 = asyncio.get_running_loop(), time.perf_counter()
    assert isinstance(loop, VirtualTimeLoop) and loop.time() == 0.0
    await asyncio.sleep(3600.0)
    assert loop.time() == 3600.0
    with pytest.raises(TimeoutError):
        async with asyncio.timeout(2.0):
            await asyncio.sleep(5.0)
    assert loop.time() == 3602.0
    busy_until = time.perf_counter() + 0.02
    while time.perf_counter() < busy_until:          # 20 ms of real work ...
        pass
    assert loop.time() == 3602.0                     # ... in no virtual time
    clock = LoopClock()
    await clock.sleep_until(3610.5)
    assert clock.now_s() == 3610.5
    assert time.perf_counter() - wall0 < 1.0


def _vehicle_heartbeat(codec: Codec) -> bytes:
    return codec.encode_one(mav.MAVLink_heartbeat_message(
        mav.MAV_TYPE_QUADROTOR, mav.MAV_AUTOPILOT_PX4, 0, 0, mav.MAV_STATE_STANDBY, 3))


@virtual_time
async def test_memory_wire_carries_real_frames_on_the_next_turn_and_cut_drops_them():
    network, vehicle_codec, heard = MemoryNetwork(), Codec(1), []
    wire = network.wire(ENDPOINT)
    wire.attach_vehicle(lambda data: heard.extend(vehicle_codec.decode(data)))
    async with Transports(255, None, None, make=network) as transports:
        async with VehicleLink(VehicleSettings(1, ENDPOINT),
                               await transports.get(ENDPOINT, "vehicle 1"),
                               now_s=LoopClock().now_s) as link:
            link.send_heartbeat()
            assert heard == []                        # not inside the sender's call
            await asyncio.sleep(0)
            assert [m.get_type() for m in heard] == ["HEARTBEAT"]
            assert heard[0].get_srcSystem() == 255   # the ground station's codec encoded it
            assert not link.link_up()
            wire.to_gcs(_vehicle_heartbeat(vehicle_codec))
            await asyncio.sleep(0)
            assert link.link_up() and link.stats.received == 1
            wire.cut = True
            link.send_heartbeat()
            wire.to_gcs(_vehicle_heartbeat(vehicle_codec))
            await asyncio.sleep(0.01)
            assert len(heard) == 1 and link.stats.received == 1
            assert wire.stats.dropped == 2 and wire.stats.to_vehicle == wire.stats.to_gcs == 1
            await asyncio.sleep(3.0)
            assert not link.link_up()                # silent past link_timeout_s
