"""Failsafes, signing, fuzzing and injected link faults, over loopback UDP."""

from __future__ import annotations

import asyncio
import contextlib
import functools
import socket
import time

import numpy as np
import pytest
from pymavlink import mavutil

from drca_common.mocap_wire import decode_frame
from gcs.io.ports import free_udp_ports
from sitl_mock.config import LinkFaults, MocapConfig, ServerConfig, VehicleConfig
from tests.integration import mavutil_client as mc
from tests.integration.sitl_net import LOCALHOST, running

IdealConfig = functools.partial(VehicleConfig, ideal=True)
"""These tests pin the --ideal (instant) vehicle; test_sitl_realism.py the realistic one."""

pytestmark = [pytest.mark.integration, pytest.mark.asyncio, pytest.mark.timeout(60)]
M = mavutil.mavlink
AIRBORNE = (0.0, 0.0, -2.0)  # starts armed and holding at 2 m: no takeoff needed
KEY = bytes(range(100, 132))


def px4_offboard_loss(port: int) -> float:
    m = mc.connect(f"udpin:{LOCALHOST}:{port}")
    try:
        m.param_set_send("COM_OF_LOSS_T", 0.5)
        assert mc.pump(m, 2, until=lambda x: x.get_type() == "PARAM_VALUE") is not None
        mc.pump(m, 0.5, vel=(1.0, 0.0, 0.0))
        m.set_mode("OFFBOARD")
        mc.wait_mode(m, "OFFBOARD", 2.0, vel=(1.0, 0.0, 0.0))
        mc.pump(m, 1.0, vel=(1.0, 0.0, 0.0))
        mc.setpoint(m, 1.0)
        stopped = time.monotonic()
        mc.wait_mode(m, "LOITER", 2.0)
        return time.monotonic() - stopped
    finally:
        m.close()


def ardupilot_guided_timeout(port: int) -> tuple[float, float, str]:
    m = mc.connect(f"udpin:{LOCALHOST}:{port}")
    try:
        m.param_set_send("GUID_TIMEOUT", 1.5)
        assert mc.pump(m, 2, until=lambda x: x.get_type() == "PARAM_VALUE") is not None
        m.set_mode("GUIDED")
        mc.wait_mode(m, "GUIDED", 2.0)
        mc.pump(m, 2.0, vel=(1.0, 0.0, 0.0))
        mc.setpoint(m, 1.0)
        mc.pump(m, 1.2)
        before = mc.last(m, "LOCAL_POSITION_NED").vx  # still flying the last target
        mc.pump(m, 2.0)
        after = mc.last(m, "LOCAL_POSITION_NED").vx  # stopped
        return before, after, m.flightmode
    finally:
        m.close()


async def test_px4_offboard_loss_failsafe_within_com_of_loss_t():
    gcs = free_udp_ports(1)
    cfg = ServerConfig((IdealConfig(1, "px4", start_ned_m=AIRBORNE),), base_port=0,
                       gcs=(LOCALHOST, gcs))
    async with running(cfg) as server:
        elapsed = await asyncio.to_thread(px4_offboard_loss, gcs)
        assert 0.45 < elapsed < 0.85  # COM_OF_LOSS_T = 0.5 s, heartbeat sent on the switch
        assert server.stats()[1]["offboard_losses"] == 1


async def test_ardupilot_guided_timeout_stops_and_stays_guided():
    gcs = free_udp_ports(1)
    cfg = ServerConfig((IdealConfig(1, "ardupilot", start_ned_m=AIRBORNE),), base_port=0,
                       gcs=(LOCALHOST, gcs))
    async with running(cfg) as server:
        before, after, mode = await asyncio.to_thread(ardupilot_guided_timeout, gcs)
        assert before == pytest.approx(1.0, abs=0.05) and abs(after) < 0.15
        assert mode == "GUIDED" and server.stats()[1]["guided_timeouts"] == 1


def signing_flow(port: int) -> tuple[int | None, int | None]:
    unsigned = mc.connect(f"udpin:{LOCALHOST}:{port}")
    try:
        refused = mc.command(unsigned, M.MAV_CMD_COMPONENT_ARM_DISARM, 1, timeout_s=1.0)
    finally:
        unsigned.close()
    signed = mc.connect(f"udpin:{LOCALHOST}:{port}")
    try:
        signed.setup_signing(KEY, sign_outgoing=True)
        accepted = mc.command(signed, M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
        assert mc.last(signed, "HEARTBEAT").get_signed()  # verified with the key
    finally:
        signed.close()
    return refused, accepted


async def test_signing_refuses_unsigned_commands():
    gcs = free_udp_ports(1)
    cfg = ServerConfig((IdealConfig(1, "px4"),), base_port=0, gcs=(LOCALHOST, gcs),
                       signing_key=KEY)
    async with running(cfg) as server:
        refused, accepted = await asyncio.to_thread(signing_flow, gcs)
        assert refused is None and accepted == 0
        assert server.stats()[1]["signing_refused"] >= 1 and server.vehicles[0].flight.armed


async def test_fuzz_random_datagrams_never_crash_a_vehicle():
    cfg = ServerConfig((IdealConfig(1, "px4"), IdealConfig(2, "ardupilot")), base_port=0,
                       gcs=None)
    rng = np.random.default_rng(7)
    good = mavutil.mavlink.MAVLink_command_long_message(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0)
    frame = good.pack(mavutil.mavlink.MAVLink(None, 255, 190))
    async with running(cfg) as server:
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            for k in range(4000):
                if k % 2:
                    data = rng.integers(0, 256, int(rng.integers(1, 400)), np.uint8).tobytes()
                else:
                    data = frame[: int(rng.integers(1, len(frame)))]
                for port in server.ports:
                    sock.sendto(data, (LOCALHOST, port))
                if k % 50 == 0:
                    await _read_by_every_vehicle(server, k + 1)
            await asyncio.sleep(0.3)
            sock.sendto(frame, (LOCALHOST, server.ports[0]))
            sock.settimeout(2.0)
            replies = await asyncio.to_thread(_recv_until_ack, sock)
        finally:
            sock.close()
        assert replies == 400
        for sys_id, stats in server.stats().items():
            assert stats["datagrams"] >= 3600, sys_id  # a few may be lost in the socket buffer
            assert stats["bad_datagrams"] >= stats["datagrams"] - 2, sys_id  # all but the arm
            assert stats["handler_errors"] == 0
        assert server.vehicles[0].flight.armed and server.ticks > 50


async def _read_by_every_vehicle(server, sent: int, timeout_s: float = 2.0) -> None:
    """Wait until each vehicle has read the ``sent`` datagrams (or ``timeout_s``): the kernel
    drops what a full socket buffer cannot hold, and on a loaded machine the vehicles read
    slowly (a fixed 5 ms pause let 40 % of them go at load average 10)."""
    with contextlib.suppress(TimeoutError):
        async with asyncio.timeout(timeout_s):
            while min(st["datagrams"] for st in server.stats().values()) < sent:
                await asyncio.sleep(0.002)


def _recv_until_ack(sock: socket.socket) -> int:
    mav = mavutil.mavlink.MAVLink(None)
    while True:
        for msg in mav.parse_buffer(sock.recv(4096)) or []:
            if msg.get_type() == "COMMAND_ACK":
                return int(msg.command)


def delayed_ack(port: int) -> tuple[float, float]:
    m = mc.connect(f"udpin:{LOCALHOST}:{port}")
    try:
        t0 = time.monotonic()
        ack = None
        while ack is None and time.monotonic() - t0 < 6.0:  # resend every 0.5 s, as MAVSDK
            m.mav.command_long_send(1, 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
            ack = mc.pump(m, 0.5, until=lambda x: x.get_type() == "COMMAND_ACK")
        assert ack is not None and ack.result == 0
        ack_s = time.monotonic() - t0
        t0 = time.monotonic()
        n = 0
        while time.monotonic() - t0 < LPN_WINDOW_S:
            if m.recv_match(type="LOCAL_POSITION_NED", blocking=True, timeout=0.1):
                n += 1
        return ack_s, n / LPN_WINDOW_S
    finally:
        m.close()


#: How long the loss is measured [s] (90 position samples at 30 Hz).
LPN_WINDOW_S = 3.0


async def test_command_delay_latency_and_loss():
    gcs = free_udp_ports(1)
    faults = LinkFaults(loss=0.3, latency_s=0.05, command_delay_s=1.0)
    cfg = ServerConfig((IdealConfig(1, "px4", faults=faults),), base_port=0,
                       gcs=(LOCALHOST, gcs), seed=3)
    async with running(cfg) as server:
        ack_s, lpn_hz = await asyncio.to_thread(delayed_ack, gcs)
        assert 1.1 <= ack_s < 5.0  # >= 1.0 s command delay + 2 x 50 ms latency
        # ~30 % of the datagrams lost: 21 +- 1.5 Hz (binomial over the window); 26 Hz was seen
        # once over a 1.5 s window under load (a latency backlog released into it)
        assert 30 * 0.45 < lpn_hz < 30 * 0.9
        stats = server.stats()[1]
        assert stats["dropped_out"] > 0 and stats["dropped_in"] >= 0 and stats["delayed"] > 0
        assert server.vehicles[0].flight.armed


async def test_mocap_frames_over_udp():
    recv = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    recv.bind((LOCALHOST, 0))
    recv.setblocking(False)
    mocap = MocapConfig((LOCALHOST, recv.getsockname()[1]), latency_s=0.010, noise_std_m=0.001,
                        origin_ned_m=(0.0, -100.0, 0.0))  # origin 100 m west
    cfg = ServerConfig((IdealConfig(4, start_ned_m=(1.0, 2.0, 0.0)),
                        IdealConfig(9, start_ned_m=(-3.0, 0.0, -1.5))), base_port=0, gcs=None,
                       mocap=mocap)
    loop = asyncio.get_running_loop()
    frames, lags = [], []
    try:
        async with running(cfg) as server:
            await asyncio.sleep(0.2)
            t_end = time.monotonic() + 1.0
            while time.monotonic() < t_end:
                data = await asyncio.wait_for(loop.sock_recv(recv, 65536), 1.0)
                frame = decode_frame(data)
                lags.append(time.monotonic_ns() // 1000 - frame.timestamp_us)
                frames.append(frame)
            assert server.mocap is not None and server.mocap.sent > 90
    finally:
        recv.close()
    # 100 Hz: the cadence, as the median spacing of the frames' stamps [µs]. The mean rate fell
    # to 84 Hz at load average 8, where the publisher skips frames it is too late for (by design)
    period_us = np.median(np.diff([fr.timestamp_us for fr in frames]))
    assert period_us == pytest.approx(10_000, rel=0.15)
    f = frames[-1]
    assert f.body_id.tolist() == [4, 9]
    assert f.pos_m[0] == pytest.approx([102.0, 1.0, 0.0], abs=0.01)  # ENU from the origin
    assert f.pos_m[1] == pytest.approx([100.0, -3.0, 1.5], abs=0.01)
    assert np.median(lags) >= 10_000  # the configured latency, µs
    numbers = [fr.frame_number for fr in frames]
    assert numbers == sorted(numbers)
