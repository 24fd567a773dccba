"""A MAVLink hub for tests, as mavlink-router or a telemetry radio: sitl-mock vehicles' UDP
sockets on one side, one byte stream (a TCP server, a TCP client, or a pty) on the other.

Frames from the stream are parsed and sent, one datagram each, to every vehicle of the hub (a
vehicle drops what is not addressed to it). Each datagram from a vehicle is written to the stream
cut in two at a random byte, 1 ms apart, so the ground station's parser sees frames split
across reads (``split_writes`` counts them). With ``deny_acks``, every COMMAND_LONG is answered
first with three MAV_RESULT_DENIED acks from the vehicle addressed to another ground station
(254/190), as on a bus shared with a second GCS.
"""

from __future__ import annotations

import asyncio
import contextlib
import os
import random
import tty
from collections.abc import AsyncIterator, Callable

from pymavlink.dialects.v20 import common as mav


class _Vehicle(asyncio.DatagramProtocol):
    def __init__(self, hub: Hub) -> None:
        self.hub = hub

    def datagram_received(self, data: bytes, addr) -> None:
        self.hub.queue.put_nowait(data)


class Hub:
    def __init__(self, ports: dict[int, int], *, deny_acks: bool = False, seed: int = 1) -> None:
        self.ports = ports
        self.deny_acks = deny_acks
        self.rng = random.Random(seed)
        self.parser = mav.MAVLink(None)
        self.parser.robust_parsing = True
        self.vehicles: dict[int, asyncio.DatagramTransport] = {}
        self.queue: asyncio.Queue[bytes] = asyncio.Queue()
        self.write: Callable[[bytes], None] | None = None
        self.split_writes = 0
        self.denied_sent = 0
        self.commands_seen = 0
        self._tasks: list[asyncio.Task] = []

    async def __aenter__(self) -> Hub:
        loop = asyncio.get_running_loop()
        for sys_id, port in self.ports.items():
            self.vehicles[sys_id], _ = await loop.create_datagram_endpoint(
                lambda: _Vehicle(self), remote_addr=("127.0.0.1", port))
        self._tasks = [asyncio.create_task(self._pump()), asyncio.create_task(self._hello())]
        return self

    async def __aexit__(self, *exc) -> None:
        for task in self._tasks:
            task.cancel()
        for t in self.vehicles.values():
            t.close()

    async def _hello(self) -> None:
        """Introduce the hub to the vehicles (sitl-mock pushes only to peers it heard)."""
        node = mav.MAVLink(None, srcSystem=253, srcComponent=190)
        while True:
            frame = mav.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3).pack(node)
            for t in self.vehicles.values():
                t.sendto(frame)
            await asyncio.sleep(1.0)

    async def _pump(self) -> None:
        while True:
            data = await self.queue.get()
            if self.write is None:
                continue
            cut = self.rng.randint(1, len(data) - 1) if len(data) > 1 else len(data)
            self.write(data[:cut])
            if cut < len(data):
                self.split_writes += 1
                await asyncio.sleep(0.001)
                if self.write is not None:
                    self.write(data[cut:])

    def from_stream(self, data: bytes) -> None:
        for msg in self.parser.parse_buffer(data) or []:
            if msg.get_type() == "BAD_DATA":
                continue
            if msg.get_type() == "COMMAND_LONG":
                self.commands_seen += 1
                if self.deny_acks:
                    self._deny(msg)
            frame = bytes(msg.get_msgbuf())
            for t in self.vehicles.values():
                t.sendto(frame)

    def _deny(self, cmd) -> None:
        if self.write is None or cmd.target_system not in self.vehicles:
            return
        node = mav.MAVLink(None, srcSystem=cmd.target_system, srcComponent=1)
        for _ in range(3):         # queued, so they never land inside a half-written frame
            self.queue.put_nowait(mav.MAVLink_command_ack_message(
                cmd.command, mav.MAV_RESULT_DENIED, 0, 0, 254, 190).pack(node))
            self.denied_sent += 1


@contextlib.asynccontextmanager
async def tcp_server(hub: Hub) -> AsyncIterator[tuple[int, Callable[[], None]]]:
    """The hub as a TCP server (ArduPilot SITL's tcp:5760): yields (port, drop the client)."""
    current: list[asyncio.StreamWriter] = []

    async def client(reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        current[:] = [writer]
        hub.write = writer.write
        try:
            while data := await reader.read(4096):
                hub.from_stream(data)
        except ConnectionError:
            pass
        finally:
            if current == [writer]:
                hub.write = None
            writer.close()

    def drop() -> None:
        hub.write = None
        for writer in current:
            writer.close()

    server = await asyncio.start_server(client, "127.0.0.1", 0)
    try:
        yield server.sockets[0].getsockname()[1], drop
    finally:
        server.close()
        drop()


@contextlib.asynccontextmanager
async def tcp_client(hub: Hub, port: int) -> AsyncIterator[None]:
    """The hub as a TCP client of the ground station's ``tcpin`` port (retries until it listens)."""
    async def run() -> None:
        while True:
            try:
                reader, writer = await asyncio.open_connection("127.0.0.1", port)
            except OSError:
                await asyncio.sleep(0.1)
                continue
            hub.write = writer.write
            try:
                while data := await reader.read(4096):
                    hub.from_stream(data)
            except ConnectionError:
                pass
            finally:
                hub.write = None
                writer.close()

    task = asyncio.create_task(run())
    try:
        yield
    finally:
        task.cancel()


@contextlib.asynccontextmanager
async def pty_radio(hub: Hub) -> AsyncIterator[str]:
    """The hub behind a pty pair, as a telemetry radio: yields the device the GCS opens."""
    master, slave = os.openpty()
    tty.setraw(slave)
    os.set_blocking(master, False)
    loop = asyncio.get_running_loop()

    def readable() -> None:
        with contextlib.suppress(BlockingIOError, OSError):
            hub.from_stream(os.read(master, 4096))

    def write(data: bytes) -> None:
        with contextlib.suppress(BlockingIOError, OSError):
            os.write(master, data)

    loop.add_reader(master, readable)
    hub.write = write
    try:
        yield os.ttyname(slave)
    finally:
        hub.write = None
        loop.remove_reader(master)
        os.close(master)
        os.close(slave)
