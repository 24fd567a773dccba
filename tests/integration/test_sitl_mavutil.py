"""sitl_mock driven by pymavlink's mavutil (udpin, the way scripts and MAVProxy connect)."""

from __future__ import annotations

import asyncio
import functools

import pytest
from pymavlink import mavutil

from gcs.io.ports import free_udp_ports
from sitl_mock.config import ServerConfig, VehicleConfig
from tests.integration import mavutil_client as mc
from tests.integration.sitl_net import LOCALHOST, running

IdealConfig = functools.partial(VehicleConfig, ideal=True)
"""These tests pin the --ideal (instant) vehicle; test_sitl_realism.py the realistic one."""

pytestmark = [pytest.mark.integration, pytest.mark.asyncio, pytest.mark.timeout(60)]
M = mavutil.mavlink


def flow(port: int, flavour: str) -> None:
    m = mc.connect(f"udpin:{LOCALHOST}:{port}")
    try:
        hb = m.recv_match(type="HEARTBEAT", blocking=True, timeout=2)
        assert hb.autopilot == (12 if flavour == "px4" else 3) and hb.type == 2
        assert m.flightmode == ("LOITER" if flavour == "px4" else "STABILIZE")
        if flavour == "ardupilot":
            m.set_mode("GUIDED")
            mc.wait_mode(m, "GUIDED")
        else:
            m.param_set_send("MIS_TAKEOFF_ALT", 1.5)
            value = mc.pump(m, 2, until=lambda x: x.get_type() == "PARAM_VALUE")
            assert value.param_id == "MIS_TAKEOFF_ALT" and value.param_value == 1.5
        m.arducopter_arm()
        mc.pump(m, 2, until=lambda x: x.get_type() == "HEARTBEAT" and m.motors_armed())
        assert m.motors_armed()
        alt = mc.NAN if flavour == "px4" else 1.5  # PX4: NaN = MIS_TAKEOFF_ALT
        assert mc.command(m, M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, mc.NAN, 0, 0, alt) == 0
        if flavour == "px4":
            mc.wait_mode(m, "TAKEOFF", 1.5)
            mc.wait_mode(m, "LOITER", 6.0)  # PX4 holds after takeoff
        assert mc.pump(m, 6, until=lambda x: x.get_type() == "LOCAL_POSITION_NED"
                       and x.z < -1.4) is not None
        mc.pump(m, 0.5, vel=(0.0, 1.0, 0.0))
        if flavour == "px4":
            m.set_mode("OFFBOARD")
            mc.wait_mode(m, "OFFBOARD", 2.0, vel=(0.0, 1.0, 0.0))
        start = mc.last(m, "LOCAL_POSITION_NED")
        mc.pump(m, 2.5, vel=(0.0, 1.0, 0.0))
        now = mc.last(m, "LOCAL_POSITION_NED")
        assert now.vy == pytest.approx(1.0, abs=0.05) and abs(now.vx) < 0.05
        assert 1.6 < now.y - start.y < 2.8
        assert mc.command(m, M.MAV_CMD_NAV_LAND) == 0
        mc.wait_mode(m, "LAND", 1.0)
        landed = mc.pump(m, 6, until=lambda x: x.get_type() == "EXTENDED_SYS_STATE"
                         and x.landed_state == M.MAV_LANDED_STATE_ON_GROUND)
        assert landed is not None
        m.arducopter_disarm()
        mc.pump(m, 2, until=lambda x: x.get_type() == "HEARTBEAT" and not m.motors_armed())
        assert not m.motors_armed()
    finally:
        m.close()


@pytest.mark.parametrize("flavour", ["px4", "ardupilot"])
async def test_mavutil_flow(flavour):
    gcs = free_udp_ports(1)
    cfg = ServerConfig((IdealConfig(1, flavour),), base_port=0, gcs=(LOCALHOST, gcs))
    async with running(cfg) as server:
        await asyncio.to_thread(flow, gcs, flavour)
        stats = server.stats()[1]
        assert stats["handler_errors"] == 0 and stats["bad_datagrams"] == 0


def shared_port_commands(port: int) -> set[int]:
    m = mc.connect(f"udpin:{LOCALHOST}:{port}")
    try:
        seen = set()
        mc.pump(m, 1.5, until=lambda x: seen.add(x.get_srcSystem()) and False)
        m.target_system = 2
        assert mc.command(m, M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == 0
        return seen
    finally:
        m.close()


async def test_shared_gcs_port_routes_by_sysid():
    """All vehicles push to one port; mavutil's replies reach every socket; only sysid 2 arms."""
    gcs = free_udp_ports(1)
    cfg = ServerConfig(tuple(IdealConfig(i, "px4") for i in (1, 2, 3)), base_port=0,
                       gcs=(LOCALHOST, gcs), gcs_per_vehicle=False)
    async with running(cfg) as server:
        seen = await asyncio.to_thread(shared_port_commands, gcs)
        assert seen == {1, 2, 3}
        assert [v.flight.armed for v in server.vehicles] == [False, True, False]
        stats = server.stats()
        assert stats[1]["foreign"] >= 1 and stats[3]["foreign"] >= 1 and stats[2]["foreign"] == 0
