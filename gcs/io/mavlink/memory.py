"""An in-memory MAVLink transport: datagrams to and from a vehicle in this process (tests).

The httpx ``MockTransport`` of the link layer. :class:`MemoryNetwork` is a transport factory
(``Transports(make=...)``, ``run_daemon(make_transport=...)``): every endpoint it is asked for
becomes a :class:`MemoryTransport` at one end of a :class:`MemoryWire`, and whatever plays the
vehicle (sitl_mock's vehicles in ``tests/virtual``) attaches to the other end by the same
endpoint string. Everything above the transport (codec, routing, peer lock, signing, .tlog,
link stats) is the real code; only the socket is replaced.

A datagram is delivered on the next turn of the event loop (``call_soon``), never inside the
sender's call, as a socket would: no re-entrance, and no time passes, so under a virtual clock
(tests/virtual) a whole flight runs without one real sleep. ``MemoryWire.cut`` drops everything in
both directions (the vehicle stops answering) until it is set back.
"""

from __future__ import annotations

import asyncio
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from gcs.io.mavlink.transport import Route, Transport

Receive = Callable[[bytes], None]


@dataclass
class WireStats:
    """Datagrams carried and dropped by one wire, per direction."""

    to_vehicle: int = 0
    to_gcs: int = 0
    dropped: int = 0
    """Dropped while cut, or with nobody attached at the far end."""


class MemoryWire:
    """A datagram pipe between one ground-station transport and one in-process vehicle."""

    def __init__(self, endpoint: str) -> None:
        self.endpoint = endpoint
        self.cut = False
        """True: every datagram is dropped, both ways (a link cut, a silent vehicle)."""
        self.stats = WireStats()
        self._gcs: Receive | None = None
        self._vehicle: Receive | None = None

    def attach_gcs(self, receive: Receive | None) -> None:
        self._gcs = receive

    def attach_vehicle(self, receive: Receive | None) -> None:
        self._vehicle = receive

    def to_vehicle(self, data: bytes) -> None:
        if self._pass(self._vehicle, data):
            self.stats.to_vehicle += 1

    def to_gcs(self, data: bytes) -> None:
        if self._pass(self._gcs, data):
            self.stats.to_gcs += 1

    def _pass(self, receive: Receive | None, data: bytes) -> bool:
        if self.cut or receive is None:
            self.stats.dropped += 1
            return False
        asyncio.get_running_loop().call_soon(receive, data)
        return True


class MemoryTransport(Transport):
    """One endpoint whose single peer is the far end of a :class:`MemoryWire`."""

    one_peer = True

    def __init__(self, *args: Any, wire: MemoryWire, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.wire = wire
        self._open = False

    async def open(self) -> None:
        self.wire.attach_gcs(self._datagram)
        self._open = True

    def _datagram(self, data: bytes) -> None:
        if self._open:
            self._receive(self.codec.decode(data), self.endpoint)

    def _write(self, route: Route, data: bytes) -> bool:
        if not self._open:
            return False
        self.wire.to_vehicle(data)
        return True

    async def close(self) -> None:
        self._open = False
        self.wire.attach_gcs(None)


class MemoryNetwork:
    """The transport factory: one wire per endpoint string, made on first use by either end."""

    def __init__(self) -> None:
        self.wires: dict[str, MemoryWire] = {}

    def wire(self, endpoint: str) -> MemoryWire:
        found = self.wires.get(endpoint)
        if found is None:
            found = self.wires[endpoint] = MemoryWire(endpoint)
        return found

    def __call__(self, endpoint: str, host: str, port: int, **kwargs: Any) -> Transport:
        """``Transports``' factory signature: (endpoint, host, port, codec=, new_decoder=,
        tlog=)."""
        return MemoryTransport(endpoint, host, port, wire=self.wire(endpoint), **kwargs)
