"""The fleet's setpoint send path (gcs.io.mavlink.setpoints) over real loopback sockets: udpout
frames written by the compiled kernel, a udpin vehicle's through its transport to its locked
peer, a refused write falling back to asyncio's path, a signed link through pymavlink; each
frame once on the wire and once in the .tlog, with its codec's sequence."""

from __future__ import annotations

import asyncio
import socket
import time

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mav

from drca_common.mavlink_codec import Codec
from drca_common.setpoint_frames import velocity_frames
from gcs.io.mavlink.link import VehicleLink
from gcs.io.mavlink.setpoints import SetpointSender, send_velocities
from gcs.io.mavlink.tlog import TlogWriter
from gcs.io.mavlink.transport import Transports
from gcs.io.ports import free_udp_port
from gcs.kernels.setpoint_numba import SEQ, TARGET
from gcs.settings import VehicleSettings

pytestmark = pytest.mark.asyncio


def _udp() -> socket.socket:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    s.settimeout(2.0)
    return s


def _records(raw: bytes) -> list[bytes]:
    out, k = [], 0
    while k < len(raw):
        length, signed = raw[k + 9], raw[k + 10] & 1
        size = 12 + length + (13 if signed else 0)
        out.append(raw[k + 8:k + 8 + size])
        k += 8 + size
    return out


async def test_udpout_udpin_and_signed_setpoints_each_leave_once_and_are_logged(tmp_path):
    vehicles = [_udp() for _ in range(3)]           # udpout peers: vehicles 1-3
    udpin_vehicle = _udp()                           # vehicle 4 sends to our udpin port
    udpin_port = free_udp_port()
    tlog = TlogWriter(tmp_path / "run.tlog")
    async with Transports(255, None, tlog) as pool, \
            Transports(255, bytes(range(32)), None) as signed_pool:
        links = []
        for sys_id, sock in enumerate(vehicles, start=1):
            endpoint = f"udpout:127.0.0.1:{sock.getsockname()[1]}"
            links.append(VehicleLink(VehicleSettings(sys_id, endpoint),
                                     await pool.get(endpoint, "v"), now_s=time.monotonic))
        udpin = f"udpin:127.0.0.1:{udpin_port}"
        links.append(VehicleLink(VehicleSettings(4, udpin), await pool.get(udpin, "v"),
                                 now_s=time.monotonic))
        signed_sock = _udp()
        signed_ep = f"udpout:127.0.0.1:{signed_sock.getsockname()[1]}"
        links.append(VehicleLink(VehicleSettings(5, signed_ep), await signed_pool.get(
            signed_ep, "v"), now_s=time.monotonic))
        for link in links:
            await link.__aenter__()
        assert send_velocities(links[3:4], np.zeros((1, 3))) == []   # not locked yet: dropped
        assert (links[3].stats.setpoints, links[3].stats.sent) == (1, 0)
        assert [link.transport.direct_fd >= 0 for link in links] == [True] * 3 + [False] * 2
        udpin_vehicle.sendto(Codec(4).encode([mav.MAVLink_heartbeat_message(2, 12, 1, 0, 3, 3)]),
                             ("127.0.0.1", udpin_port))
        async with asyncio.timeout(2):
            while links[3]._route.peer is None:
                await asyncio.sleep(0.005)
        seq0 = [link.transport.codec.mav.seq for link in links]
        vel = np.array([[1.0, -2.0, 0.5], [0.0, 0.0, 0.0], [3.25, 1.5, -0.25],
                        [0.1, 0.2, 0.3], [-1.0, 1.0, 0.0]])
        assert send_velocities(links, vel) == []
        got = [s.recv(300) for s in (*vehicles, udpin_vehicle, signed_sock)]
        for k in range(4):                           # the reference's bytes, with each seq
            assert got[k] == velocity_frames(255, 190, seq0[k], np.array([k + 1]),
                                             vel[k:k + 1])[0]
        signed = Codec(5, signing_key=bytes(range(32))).decode(got[4])
        assert [m.get_type() for m in signed] == ["SET_POSITION_TARGET_LOCAL_NED"]
        assert [link.transport.codec.mav.seq for link in links] == [(s + 1) % 256 for s in seq0]
        assert [(link.stats.setpoints, link.stats.sent) for link in links] == [
            (1, 1), (1, 1), (1, 1), (2, 1), (1, 1)]
        for link in links:
            await link.__aexit__()
    tlog.close()
    records = _records((tmp_path / "run.tlog").read_bytes())
    setpoints = [r for r in records if r[7] == mav.MAVLINK_MSG_ID_SET_POSITION_TARGET_LOCAL_NED]
    assert sorted(setpoints) == sorted(got[:4])      # the unsigned pool's tlog: one each
    assert len(records) == 5                         # and vehicle 4's heartbeat
    for s in (*vehicles, udpin_vehicle, signed_sock):
        s.close()


async def test_a_failed_write_goes_through_asyncio_and_a_closed_socket_is_never_written():
    """The kernel's write fails (here: a descriptor that is no socket, EBADF): that frame
    leaves through asyncio's path, once, in sequence. Once the transport closes, its
    descriptor (another file's, perhaps, soon) is no longer written to: the loop's one sender
    sees each change of socket at its next send."""
    live = _udp()
    endpoint = f"udpout:127.0.0.1:{live.getsockname()[1]}"
    async with Transports(255, None, None) as pool:
        link = VehicleLink(VehicleSettings(1, endpoint), await pool.get(endpoint, "v"),
                           now_s=time.monotonic)
        await link.__aenter__()
        transport, vel = link.transport, np.zeros((1, 3))
        sender, row = SetpointSender([link]), np.array([0])
        assert sender.send(row, vel) == []
        real_fd, transport.direct_fd = transport.direct_fd, 1 << 20     # EBADF in the kernel
        assert sender.send(row, vel) == []
        transport.direct_fd = real_fd
        assert [live.recv(300)[4] for _ in range(2)] == [0, 1]            # seq, in order
        assert (link.stats.sent, transport.stats.socket_errors) == (2, 0)
        transport._transport.close()                  # asyncio closes it (a fatal error)
        await asyncio.sleep(0)
        assert transport.direct_fd == -1
        assert sender.send(row, vel) == []             # asyncio's closed transport drops it
        live.settimeout(0.05)
        with pytest.raises(TimeoutError):
            live.recv(300)
        await link.__aexit__()
    live.close()


async def test_a_tick_takes_every_codecs_sequence_number_at_once_in_step_with_its_other_frames():
    """One Transports keeps its codecs' sequence numbers in one array: the sender takes and
    advances a tick's together, and a heartbeat packed by pymavlink in between continues the
    same vehicle's sequence (a gap or a repeat would read as loss to the autopilot)."""
    socks = [_udp() for _ in range(3)]
    async with Transports(255, None, None) as pool:
        links = []
        for sys_id, sock in enumerate(socks, start=1):
            endpoint = f"udpout:127.0.0.1:{sock.getsockname()[1]}"
            links.append(VehicleLink(VehicleSettings(sys_id, endpoint),
                                     await pool.get(endpoint, "v"), now_s=time.monotonic))
            await links[-1].__aenter__()
        assert all(link.transport.codec.seq_row[0] is pool.seq_counters for link in links)
        links[2].transport.codec.mav.seq = 254          # wraps at 256
        sender, vel = SetpointSender(links), np.zeros((3, 3))
        assert sender.send(np.arange(3), vel) == []
        links[0].send_heartbeat()
        assert sender.send(np.array([0, 2]), vel[:2]) == []
        got = [[frame[4] for frame in (sock.recv(300) for _ in range(n))]
               for sock, n in zip(socks, (3, 1, 2), strict=True)]
        assert got == [[0, 1, 2], [0], [254, 255]]
        assert [link.transport.codec.mav.seq for link in links] == [3, 1, 0]
        for link in links:
            await link.__aexit__()
    for sock in socks:
        sock.close()


async def test_vehicles_behind_one_udpout_share_its_sequence_in_row_order():
    """Two vehicles behind one endpoint (a router) share its codec: the kernel takes their
    frames' sequence numbers one after the other from the one counter, as pymavlink would."""
    sock = _udp()
    endpoint = f"udpout:127.0.0.1:{sock.getsockname()[1]}"
    async with Transports(255, None, None) as pool:
        links = [VehicleLink(VehicleSettings(sys_id, endpoint), await pool.get(endpoint, "v"),
                             now_s=time.monotonic) for sys_id in (1, 2)]
        for link in links:
            await link.__aenter__()
        assert links[0].transport is links[1].transport
        sender = SetpointSender(links, now_s=iter([4.5, 4.75]).__next__)
        assert sender.send(np.array([1, 0]), np.zeros((2, 3))) == []
        assert sender.sent_s == 4.5                  # on the loop's clock, once per send
        assert sender.send(np.array([0, 1]), np.zeros((2, 3))) == []
        assert sender.sent_s == 4.75
        frames = [sock.recv(300) for _ in range(4)]
        assert [(f[SEQ], f[TARGET]) for f in frames] == [(0, 2), (1, 1), (2, 1), (3, 2)]
        assert links[0].transport.codec.mav.seq == 4
        for link in links:
            await link.__aexit__()
    sock.close()
