"""A loopback UDP forwarder between a client and one server port, that a test can cut.

``cut()`` closes the proxy's port: the client's datagrams go nowhere and nothing comes back,
which is what a vehicle whose radio died looks like to the ground station.
"""

from __future__ import annotations

import asyncio


class _Side(asyncio.DatagramProtocol):
    def __init__(self, on_data) -> None:
        self.on_data = on_data

    def datagram_received(self, data: bytes, addr) -> None:
        self.on_data(data, addr)


class UdpProxy:
    def __init__(self, target_port: int) -> None:
        self.target = ("127.0.0.1", target_port)
        self.client_addr = None
        self.front: asyncio.DatagramTransport | None = None
        self.back: asyncio.DatagramTransport | None = None
        self.forwarding = True

    async def __aenter__(self) -> UdpProxy:
        loop = asyncio.get_running_loop()
        self.front, _ = await loop.create_datagram_endpoint(
            lambda: _Side(self._from_client), local_addr=("127.0.0.1", 0))
        self.back, _ = await loop.create_datagram_endpoint(
            lambda: _Side(self._from_server), remote_addr=self.target)
        return self

    @property
    def port(self) -> int:
        assert self.front is not None
        return int(self.front.get_extra_info("sockname")[1])

    def _from_client(self, data: bytes, addr) -> None:
        self.client_addr = addr
        if self.forwarding and self.back is not None:
            self.back.sendto(data)

    def _from_server(self, data: bytes, addr) -> None:
        if self.forwarding and self.front is not None and self.client_addr is not None:
            self.front.sendto(data, self.client_addr)

    def cut(self) -> None:
        self.forwarding = False

    async def __aexit__(self, *exc) -> None:
        for t in (self.front, self.back):
            if t is not None:
                t.close()
