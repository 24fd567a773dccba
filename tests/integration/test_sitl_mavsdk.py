"""sitl_mock driven by MAVSDK 4.x (``mavsdk.asyncio``), the real client, over loopback UDP."""

from __future__ import annotations

import asyncio
import functools

import pytest
from mavsdk.asyncio import ComponentType, Configuration, Mavsdk
from mavsdk.asyncio.plugins.action import ActionAsync
from mavsdk.asyncio.plugins.offboard import OffboardAsync, VelocityNedYaw
from mavsdk.asyncio.plugins.telemetry import FlightMode, LandedState, TelemetryAsync

from gcs.io.ports import free_udp_ports
from sitl_mock.config import ServerConfig, VehicleConfig
from tests.integration.sitl_net import LOCALHOST, running, wait_for

IdealConfig = functools.partial(VehicleConfig, ideal=True)
"""These tests pin the --ideal (instant) vehicle; test_sitl_realism.py the realistic one."""

pytestmark = [pytest.mark.integration, pytest.mark.asyncio, pytest.mark.timeout(60)]

VEL_N, VEL_E = 1.0, -0.5
FLY_S = 3.0


def gcs_config() -> Configuration:
    return Configuration.create_with_component_type(ComponentType.GROUND_STATION)


async def fly_flow(url: str, sys_id: int, flavour: str) -> None:
    """discover, health, arm, takeoff, offboard velocity, stop, land, disarm: as a user would."""
    async with Mavsdk(gcs_config()) as mavsdk:
        await mavsdk.add_any_connection(url)
        system = await mavsdk.first_autopilot(timeout_s=5.0)
        assert system is not None and await system.get_system_id() == sys_id
        tel, act, off = TelemetryAsync(system), ActionAsync(system), OffboardAsync(system)
        try:
            await wait_for(tel.subscribe_health_all_ok(), bool, 5.0)
            if flavour == "px4":
                await act.set_takeoff_altitude(1.5)  # PARAM_SET MIS_TAKEOFF_ALT
            alt = 1.5 if flavour == "px4" else 2.0  # MAVSDK's ArduPilot default: 2 m
            await act.arm()
            await act.takeoff()
            await wait_for(tel.subscribe_position_velocity_ned(),
                           lambda pv: pv.position.down_m < -(alt - 0.12), 8.0)
            await off.set_velocity_ned(VelocityNedYaw(VEL_N, VEL_E, 0.0, 0.0))
            await off.start()
            start = (await tel.position_velocity_ned()).position
            await asyncio.sleep(FLY_S)
            assert await off.is_active()
            assert await tel.flight_mode() == FlightMode.OFFBOARD  # ArduPilot GUIDED too
            pv = await wait_for(tel.subscribe_position_velocity_ned(), lambda _: True, 2.0)
            assert pv.velocity.north_m_s == pytest.approx(VEL_N, abs=0.05)
            assert pv.velocity.east_m_s == pytest.approx(VEL_E, abs=0.05)
            moved_n = pv.position.north_m - start.north_m
            moved_e = pv.position.east_m - start.east_m
            assert 0.75 * VEL_N * FLY_S < moved_n < 1.1 * VEL_N * FLY_S
            assert 0.75 * VEL_E * FLY_S > moved_e > 1.1 * VEL_E * FLY_S
            assert abs(pv.position.down_m + alt) < 0.15
            await off.stop()
            await act.land()
            await wait_for(tel.subscribe_landed_state(), lambda s: s == LandedState.ON_GROUND,
                           alt / 0.5 + 3.0)
            await act.disarm()  # PX4 may have auto-disarmed already: accepted either way
            await wait_for(tel.subscribe_armed(), lambda armed: not armed, 3.0)
        finally:
            for plugin in (off, act, tel):
                plugin.destroy()


async def test_single_px4_vehicle_full_flow():
    gcs = free_udp_ports(1)
    cfg = ServerConfig((IdealConfig(1, "px4"),), base_port=0, gcs=(LOCALHOST, gcs))
    async with running(cfg) as server:
        await fly_flow(f"udpin://{LOCALHOST}:{gcs}", 1, "px4")
        stats = server.stats()[1]
        assert stats["handler_errors"] == 0 and stats["bad_datagrams"] == 0
        assert stats["setpoints"] > 20 and stats["offboard_losses"] == 0


async def test_three_vehicles_three_ports_at_once():
    gcs = free_udp_ports(3)
    flavours = ("px4", "ardupilot", "px4")
    cfg = ServerConfig(tuple(IdealConfig(i + 1, f, start_ned_m=(0.0, 3.0 * i, 0.0))
                             for i, f in enumerate(flavours)),
                       base_port=0, gcs=(LOCALHOST, gcs), gcs_per_vehicle=True)
    async with running(cfg) as server:
        async with asyncio.TaskGroup() as tg:
            for i, flavour in enumerate(flavours):
                tg.create_task(fly_flow(f"udpin://{LOCALHOST}:{gcs + i}", i + 1, flavour))
        for sys_id, stats in server.stats().items():
            assert stats["foreign"] == 0, sys_id  # one port per vehicle: no cross-traffic
            assert stats["handler_errors"] == 0


async def test_mavsdk_udpout_to_the_vehicle_port():
    """No --gcs: MAVSDK connects out to the vehicle's own port; its heartbeat introduces it."""
    cfg = ServerConfig((IdealConfig(7, "px4"),), base_port=0, gcs=None)
    async with running(cfg) as server, Mavsdk(gcs_config()) as mavsdk:
        await mavsdk.add_any_connection(f"udpout://{LOCALHOST}:{server.ports[0]}")
        system = await mavsdk.first_autopilot(timeout_s=5.0)
        assert system is not None and await system.get_system_id() == 7
        tel, act = TelemetryAsync(system), ActionAsync(system)
        try:
            await wait_for(tel.subscribe_health_all_ok(), bool, 5.0)
            await act.arm()
            await wait_for(tel.subscribe_armed(), bool, 3.0)
        finally:
            act.destroy()
            tel.destroy()
