"""Arming a vehicle that refuses for a moment (VehicleLink.arm), in virtual time.

GPS-less ArduCopter sets its pre-arm bit a little before its home: the first arm is refused
with "Arm: AHRS: waiting for home" (measured in make test-sitl). A refusal with every sensor
healthy is retried; a refusal while a sensor is unhealthy is final, and names what the
autopilot said.
"""

from __future__ import annotations

import asyncio

import pytest
from pymavlink.dialects.v20 import common as mav

from drca_common.mavlink_codec import Codec
from gcs.clock import LoopClock
from gcs.errors import CommandRejected
from gcs.io.mavlink.link import ARM_RETRY_FOR_S, VehicleLink
from gcs.io.mavlink.memory import MemoryNetwork
from gcs.io.mavlink.transport import Transports
from gcs.settings import VehicleSettings
from tests.virtual.virtual_loop import virtual_time

ENDPOINT = "udpout:127.0.0.1:14601"
ARM = mav.MAV_CMD_COMPONENT_ARM_DISARM


class RefusingVehicle:
    """Answers the first ``refusals`` arm commands FAILED, each after a STATUSTEXT, then
    ACCEPTED; reports ``unhealthy`` sensor bits in SYS_STATUS."""

    def __init__(self, network: MemoryNetwork, refusals: int, unhealthy: int = 0) -> None:
        self.codec, self.refusals, self.arm_tries = Codec(1), refusals, 0
        self.wire = network.wire(ENDPOINT)
        self.wire.attach_vehicle(self._heard)
        present = mav.MAV_SYS_STATUS_SENSOR_3D_GYRO | mav.MAV_SYS_STATUS_PREARM_CHECK | unhealthy
        self.sys_status = mav.MAVLink_sys_status_message(present, present, present & ~unhealthy,
                                                         0, 0, 0, 0, 0, 0, 0, 0, 0, 0)

    def _send(self, msg: mav.MAVLink_message) -> None:
        self.wire.to_gcs(self.codec.encode_one(msg))

    def _heard(self, data: bytes) -> None:
        for msg in self.codec.decode(data):
            if msg.get_type() != "COMMAND_LONG" or msg.command != ARM or msg.confirmation:
                continue
            self.arm_tries += 1
            if self.arm_tries <= self.refusals:
                self._send(mav.MAVLink_statustext_message(
                    mav.MAV_SEVERITY_CRITICAL, b"Arm: AHRS: waiting for home"))
                result = mav.MAV_RESULT_FAILED
            else:
                result = mav.MAV_RESULT_ACCEPTED
            self._send(mav.MAVLink_command_ack_message(ARM, result, 0, 0, 255, 0))


async def _arm(vehicle: RefusingVehicle, network: MemoryNetwork) -> float:
    """Arm through a real VehicleLink; the virtual seconds it took."""
    async with Transports(255, None, None, make=network) as transports:
        async with VehicleLink(VehicleSettings(1, ENDPOINT),
                               await transports.get(ENDPOINT, "vehicle 1"),
                               now_s=LoopClock().now_s) as link:
            vehicle._send(vehicle.sys_status)
            await asyncio.sleep(0.1)                       # SYS_STATUS delivered
            t0 = asyncio.get_running_loop().time()
            await link.arm(True)
            return asyncio.get_running_loop().time() - t0


@virtual_time
async def test_a_momentary_refusal_with_healthy_sensors_is_retried_until_armed():
    network = MemoryNetwork()
    vehicle = RefusingVehicle(network, refusals=3)
    took_s = await _arm(vehicle, network)
    assert vehicle.arm_tries == 4                          # three refusals, then accepted
    assert 3.0 <= took_s < 4.0                              # one retry a second


@virtual_time
async def test_a_refusal_that_does_not_clear_is_final_after_the_retry_time_and_says_why():
    network = MemoryNetwork()
    vehicle = RefusingVehicle(network, refusals=1000)
    with pytest.raises(CommandRejected) as info:
        await _arm(vehicle, network)
    assert str(info.value) == ('vehicle 1: MAV_CMD_COMPONENT_ARM_DISARM rejected with '
                               'MAV_RESULT_FAILED (autopilot: "Arm: AHRS: waiting for home")')
    assert ARM_RETRY_FOR_S <= vehicle.arm_tries <= ARM_RETRY_FOR_S + 1


@virtual_time
async def test_a_refusal_with_an_unhealthy_sensor_is_final_at_once():
    network = MemoryNetwork()
    vehicle = RefusingVehicle(network, refusals=1000, unhealthy=mav.MAV_SYS_STATUS_SENSOR_3D_GYRO)
    with pytest.raises(CommandRejected, match=r"MAV_RESULT_FAILED \(autopilot: \"Arm: AHRS"):
        await _arm(vehicle, network)
    assert vehicle.arm_tries == 1
