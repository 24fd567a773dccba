"""MAVLink transports in mavutil/MAVProxy spelling, asyncio throughout, shared by system id.

One :class:`Transport` per distinct endpoint (``gcs.settings.parse_endpoint``), opened by
:class:`Transports`; every ``[[vehicle]]`` on that endpoint attaches a :class:`Route` to it, so
several vehicles share one socket, TCP connection or serial port and frames are routed by their
source system id. The transport owns the codec (one sequence counter and one signing stream for
the ground station per endpoint):

- ``udpin:HOST:PORT`` binds and listens. A route is **bound to its peer**: it locks to the first
  address whose HEARTBEAT (component 1) carries its system id, or to the configured
  ``vehicle.peer``; frames of that system id from any other address are dropped (``wrong_peer``),
  frames before the lock too (``before_lock``). Replies go to the locked address only.
- ``udpout:HOST:PORT`` sends to the vehicle's port from a connected socket (the kernel drops
  datagrams from anyone else). The daemon's velocity setpoints are written to that socket
  directly (``Transport.direct_fd``, gcs.kernels.setpoint_numba), everything else through
  asyncio.
- ``tcp:HOST:PORT`` connects, and reconnects with exponential backoff (0.1 s doubling to 2 s)
  whenever the server is absent or drops the connection.
- ``tcpin:HOST:PORT`` listens; each route locks to the connection whose heartbeat names it, and
  unlocks when that connection closes.
- ``serial:DEVICE:BAUD`` (or ``DEVICE:BAUD``) opens a serial port (pyserial-asyncio-fast);
  a lost device is reopened with the same backoff.

Datagrams are parsed one by one; a byte stream (TCP, serial) has its own parser per connection,
so a frame split across reads is completed by the next read. A frame whose ``target_system`` /
``target_component`` is neither the ground station's nor 0/0 (e.g. a COMMAND_ACK meant for
another ground station on a shared bus) is dropped (``not_for_us``). Every accepted frame and
every frame sent is one record of the .tlog. A stream whose write buffer holds more than
``MAX_WRITE_BUFFER`` bytes (a slow radio) drops new frames (``send_dropped``) rather than queue
stale setpoints.
"""

from __future__ import annotations

import asyncio
import contextlib
import ipaddress
import logging
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from typing import Any

from pymavlink.dialects.v20 import common as mav

from drca_common.mavlink_codec import Codec, CodecStats, SeqCounters
from gcs.errors import ConfigError, LinkError
from gcs.io.mavlink.tlog import TlogWriter
from gcs.settings import parse_endpoint

log = logging.getLogger(__name__)

MAV_COMP_ID_MISSIONPLANNER = 190
MAX_REPORTED_PEERS = 16
"""Foreign addresses reported (one warning line each) per vehicle; the rest are only counted."""
BACKOFF_MIN_S, BACKOFF_MAX_S = 0.1, 2.0
MAX_WRITE_BUFFER = 4096
"""Bytes queued on a stream beyond which new frames are dropped: at 57600 baud, 0.7 s."""

Peer = tuple[str, int] | str
"""A datagram's or connection's source address, or the endpoint itself for one-peer kinds."""


@dataclass
class LinkStats:
    """Counters of one vehicle's route (``link_stats.vehicles`` in the run summary)."""

    received: int = 0
    """Frames delivered to the vehicle's link."""
    sent: int = 0
    setpoints: int = 0
    wrong_peer: int = 0
    """Frames with this system id from an address other than the locked peer, dropped."""
    before_lock: int = 0
    """Frames with this system id before any heartbeat locked the peer, dropped."""
    not_for_us: int = 0
    """Frames addressed to another system or component (target not ours nor 0/0), dropped."""
    send_dropped: int = 0
    """Frames not sent: no peer yet, no connection, or the stream's buffer full."""


@dataclass
class TransportStats:
    """Counters of one endpoint (``link_stats.endpoints`` in the run summary)."""

    unrouted: int = 0
    """Frames from a system id no vehicle on this endpoint has, dropped."""
    socket_errors: int = 0
    """E.g. ICMP port unreachable after the vehicle died."""
    connects: int = 0
    disconnects: int = 0
    connect_failures: int = 0


@dataclass
class Route:
    """One vehicle on a transport."""

    sys_id: int
    deliver: Callable[[mav.MAVLink_message], None]
    stats: LinkStats
    peer: Peer | None = None
    fixed_peer: bool = False
    """Configured (``vehicle.peer``) or implied by the endpoint kind: never re-locked."""
    reported: set[Peer] = field(default_factory=set)
    """Foreign addresses already warned about."""


def is_loopback(endpoint: str) -> bool:
    """Does the endpoint stay on this host (127.0.0.0/8, ::1, localhost)? Serial never does."""
    kind, host, _ = parse_endpoint(endpoint, "endpoint")
    if kind == "serial":
        return False
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def unsigned_warning(endpoints: dict[int, str], signed: bool) -> str | None:
    """One line naming the vehicles whose links leave this host unsigned, or None.

    Without MAVLink 2 signing, anyone who can reach such a link can command the vehicle or
    impersonate it on a shared bus; the peer lock only stops other addresses (docs/daemon.md).
    """
    if signed:
        return None
    remote = [f"vehicle {s} ({e})" for s, e in sorted(endpoints.items()) if not is_loopback(e)]
    if not remote:
        return None
    return (f"unsigned MAVLink on non-loopback links: {', '.join(remote)}; anyone who can "
            f"reach them can command the vehicles: set gcs.signing_key (docs/daemon.md)")


_layout_version = 0


def layout_version() -> int:
    """Changes so far, in this process, to where frames go: a transport's ``direct_fd`` or a
    link's route (gcs.io.mavlink.setpoints rebuilds its per-link arrays when it moved)."""
    return _layout_version


def layout_changed() -> None:
    global _layout_version
    _layout_version += 1


class Transport:
    """One endpoint's socket or connections, shared by the routes attached to it."""

    one_peer = True
    """Only one peer is possible (udpout, tcp, serial): routes are bound to it from the start."""

    def __init__(self, endpoint: str, host: str, port: int, *, codec: Codec,
                 new_decoder: Callable[[], Codec], tlog: TlogWriter | None) -> None:
        self.endpoint, self.host, self.port = endpoint, host, port
        self.codec = codec
        self._new_decoder = new_decoder
        self.tlog = tlog
        self.stats = TransportStats()
        self.routes: dict[int, Route] = {}
        self.last_error: str | None = None
        self._sys_id = codec.mav.srcSystem
        self._comp_id = codec.mav.srcComponent
        self._direct_fd = -1

    @property
    def direct_fd(self) -> int:
        """While >= 0: the descriptor of a connected datagram socket to the one peer that
        unsigned frames may be written to directly, bypassing asyncio (the setpoint path:
        gcs.io.mavlink.setpoints); -1 before it opens, once it closes (the descriptor may be
        another file's by then), and on every other kind of transport."""
        return self._direct_fd

    @direct_fd.setter
    def direct_fd(self, fd: int) -> None:
        self._direct_fd = fd
        layout_changed()

    # ---- routes ----------------------------------------------------------------------------
    def attach(self, sys_id: int, deliver: Callable[[mav.MAVLink_message], None],
               stats: LinkStats, peer: tuple[str, int] | None = None) -> Route:
        if sys_id in self.routes:
            raise ConfigError(f"vehicle {sys_id}: configured twice on {self.endpoint}")
        if self.one_peer:
            route = Route(sys_id, deliver, stats, self.endpoint, fixed_peer=True)
        else:
            route = Route(sys_id, deliver, stats, peer, fixed_peer=peer is not None)
        self.routes[sys_id] = route
        return route

    def detach(self, sys_id: int) -> None:
        self.routes.pop(sys_id, None)

    def peer_text(self, route: Route) -> str | None:
        if isinstance(route.peer, tuple):
            return f"{route.peer[0]}:{route.peer[1]}"
        return route.peer

    # ---- receive ---------------------------------------------------------------------------
    def _for_us(self, msg: mav.MAVLink_message) -> bool:
        target = getattr(msg, "target_system", None)
        if target is None:
            return True
        component = getattr(msg, "target_component", 0)
        if target == 0:
            return component == 0
        return target == self._sys_id and component in (0, self._comp_id)

    def _receive(self, messages: list[mav.MAVLink_message], peer: Peer) -> None:
        routes, tlog = self.routes, self.tlog
        for msg in messages:
            route = routes.get(msg.get_srcSystem())
            if route is None:
                self.stats.unrouted += 1
                continue
            if route.peer != peer:
                if route.peer is not None:
                    route.stats.wrong_peer += 1
                    self._report(route, peer)
                    continue
                if msg.get_type() != "HEARTBEAT" \
                        or msg.get_srcComponent() != mav.MAV_COMP_ID_AUTOPILOT1:
                    route.stats.before_lock += 1
                    continue
                route.peer = peer                      # the first heartbeat locks the route
                log.info("vehicle %d: %s locked to %s", route.sys_id, self.endpoint,
                         self.peer_text(route))
            if not self._for_us(msg):
                route.stats.not_for_us += 1
                continue
            if tlog is not None:
                tlog.write(msg.get_msgbuf())
            route.deliver(msg)

    def _report(self, route: Route, peer: Peer) -> None:
        if peer in route.reported or len(route.reported) >= MAX_REPORTED_PEERS:
            return
        route.reported.add(peer)
        where = f"{peer[0]}:{peer[1]}" if isinstance(peer, tuple) else peer
        log.warning("vehicle %d: frames with its system id from %s on %s, not from its peer "
                    "%s: dropped (spoofed, or a second vehicle with the same id)", route.sys_id,
                    where, self.endpoint, self.peer_text(route))

    # ---- send ------------------------------------------------------------------------------
    def send(self, route: Route, msg: mav.MAVLink_message) -> bool:
        """Encode and send one message to the route's peer; False (counted) if it could not."""
        return self.can_send(route) and self.send_frame(route, self.codec.encode_one(msg))

    def can_send(self, route: Route) -> bool:
        """Whether a frame to the route's peer can leave now (else :meth:`send` drops it)."""
        ok = self._can_send(route)
        if not ok:
            route.stats.send_dropped += 1
        return ok

    def send_frame(self, route: Route, data: bytes) -> bool:
        """One encoded frame to a route that :meth:`can_send`; False (counted) if it could
        not leave."""
        if not self._write(route, data):
            route.stats.send_dropped += 1
            return False
        if self.tlog is not None:
            self.tlog.write(data)
        return True

    def _can_send(self, route: Route) -> bool:
        return route.peer is not None

    def _write(self, route: Route, data: bytes) -> bool:
        raise NotImplementedError

    async def open(self) -> None:
        raise NotImplementedError

    async def close(self) -> None:
        raise NotImplementedError

    def record(self) -> dict[str, Any]:
        return {"vehicles": sorted(self.routes), **asdict(self.stats),
                **asdict(self.codec_stats)}

    @property
    def codec_stats(self) -> CodecStats:
        return self.codec.stats


class _Datagrams(asyncio.DatagramProtocol):
    def __init__(self, owner: UdpTransport) -> None:
        self.owner = owner

    def datagram_received(self, data: bytes, addr: tuple[str, int]) -> None:
        owner = self.owner
        owner._receive(owner.codec.decode(data), owner.endpoint if owner.one_peer else addr[:2])

    def error_received(self, exc: Exception) -> None:
        self.owner.stats.socket_errors += 1

    def connection_lost(self, exc: Exception | None) -> None:
        self.owner.direct_fd = -1           # called before asyncio closes the socket


class UdpTransport(Transport):
    """``udpin`` (bind, peers locked by heartbeat) or ``udpout`` (connected to the vehicle)."""

    def __init__(self, *args: Any, outbound: bool, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.one_peer = outbound
        self._transport: asyncio.DatagramTransport | None = None

    async def open(self) -> None:
        loop = asyncio.get_running_loop()
        addr = (self.host, self.port)
        try:
            if self.one_peer:
                self._transport, _ = await loop.create_datagram_endpoint(
                    lambda: _Datagrams(self), remote_addr=addr)
            else:
                self._transport, _ = await loop.create_datagram_endpoint(
                    lambda: _Datagrams(self), local_addr=addr)
        except OSError as exc:
            raise LinkError(f"cannot open {self.endpoint}: {exc}") from exc
        if self.one_peer and not self.codec.signs:     # udpout: connected to its one peer
            self.direct_fd = self._transport.get_extra_info("socket").fileno()

    def _write(self, route: Route, data: bytes) -> bool:
        if self._transport is None:
            return False
        if self.one_peer:
            self._transport.sendto(data)
        else:
            assert isinstance(route.peer, tuple)
            self._transport.sendto(data, route.peer)
        return True

    async def close(self) -> None:
        self.direct_fd = -1
        if self._transport is not None:
            self._transport.close()
            self._transport = None


class _Stream(asyncio.Protocol):
    """One byte-stream connection with its own parser."""

    def __init__(self, owner: StreamTransport, peer: Peer | None) -> None:
        self.owner, self.peer = owner, peer
        self.codec = owner._new_decoder()
        self.codec.stats = owner.codec_stats          # one set of counters per endpoint
        self.transport: asyncio.BaseTransport | None = None
        self.lost = asyncio.get_running_loop().create_future()

    def connection_made(self, transport: asyncio.BaseTransport) -> None:
        self.transport = transport
        if self.peer is None:
            name = transport.get_extra_info("peername")
            self.peer = (str(name[0]), int(name[1])) if name else str(id(self))
        self.owner._connected(self)

    def data_received(self, data: bytes) -> None:
        assert self.peer is not None
        self.owner._receive(self.codec.decode_stream(data), self.peer)

    def connection_lost(self, exc: Exception | None) -> None:
        self.owner._disconnected(self, exc)
        if not self.lost.done():
            self.lost.set_result(None)

    def write(self, data: bytes) -> bool:
        t = self.transport
        if not isinstance(t, asyncio.WriteTransport) or t.is_closing() \
                or t.get_write_buffer_size() > MAX_WRITE_BUFFER:
            return False
        t.write(data)
        return True

    def close(self) -> None:
        if self.transport is not None:
            self.transport.close()


class StreamTransport(Transport):
    """A byte stream with one peer (``tcp`` client, ``serial``), kept connected."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self._stream_stats = self.codec.stats
        self._conns: dict[Peer, _Stream] = {}
        self._task: asyncio.Task[None] | None = None
        self._closing = False

    @property
    def codec_stats(self) -> CodecStats:
        return self._stream_stats

    def _connected(self, stream: _Stream) -> None:
        assert stream.peer is not None
        self._conns[stream.peer] = stream
        self.stats.connects += 1

    def _disconnected(self, stream: _Stream, exc: Exception | None) -> None:
        assert stream.peer is not None
        if self._conns.get(stream.peer) is stream:
            del self._conns[stream.peer]
        self.stats.disconnects += 1
        if exc is not None:
            self.last_error = str(exc)
        if not self.one_peer:
            for route in self.routes.values():
                if route.peer == stream.peer and not route.fixed_peer:
                    route.peer = None                    # the next heartbeat locks it again

    def _can_send(self, route: Route) -> bool:
        return route.peer in self._conns

    def _write(self, route: Route, data: bytes) -> bool:
        stream = self._conns.get(route.peer) if route.peer is not None else None
        return stream is not None and stream.write(data)

    async def _connect(self) -> _Stream:
        raise NotImplementedError

    async def open(self) -> None:
        self._task = asyncio.create_task(self._keep_connected(), name=f"link {self.endpoint}")

    async def _keep_connected(self) -> None:
        delay = BACKOFF_MIN_S
        loop = asyncio.get_running_loop()
        while not self._closing:
            try:
                stream = await self._connect()
            except (OSError, ValueError) as exc:         # pyserial raises SerialException(OSError)
                self.stats.connect_failures += 1
                self.last_error = str(exc)
                await asyncio.sleep(delay)
                delay = min(2 * delay, BACKOFF_MAX_S)
                continue
            since = loop.time()
            await stream.lost
            if loop.time() - since >= BACKOFF_MAX_S:
                delay = BACKOFF_MIN_S
            await asyncio.sleep(delay)
            delay = min(2 * delay, BACKOFF_MAX_S)

    async def close(self) -> None:
        self._closing = True
        if self._task is not None:
            self._task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await self._task
        for stream in list(self._conns.values()):
            stream.close()
        self._conns.clear()


class TcpTransport(StreamTransport):
    async def _connect(self) -> _Stream:
        loop = asyncio.get_running_loop()
        _, stream = await loop.create_connection(lambda: _Stream(self, self.endpoint),
                                                 self.host, self.port)
        return stream


class SerialTransport(StreamTransport):
    """``serial:DEVICE:BAUD``: ``host`` is the device, ``port`` the baud rate."""

    async def open(self) -> None:
        try:                                     # a missing device is an error at start
            stream = await self._connect()
        except (OSError, ValueError) as exc:
            raise LinkError(f"cannot open {self.endpoint}: {exc}") from exc
        self._task = asyncio.create_task(self._reopen(stream), name=f"link {self.endpoint}")

    async def _reopen(self, stream: _Stream) -> None:
        await stream.lost
        await asyncio.sleep(BACKOFF_MIN_S)
        await self._keep_connected()

    async def _connect(self) -> _Stream:
        import serial_asyncio_fast

        loop = asyncio.get_running_loop()
        _, stream = await serial_asyncio_fast.create_serial_connection(
            loop, lambda: _Stream(self, self.endpoint), self.host, baudrate=self.port)
        assert isinstance(stream, _Stream)
        return stream


class TcpServerTransport(StreamTransport):
    """``tcpin``: listens; routes lock to the connection that heartbeats with their id."""

    one_peer = False

    async def open(self) -> None:
        loop = asyncio.get_running_loop()
        try:
            self._server = await loop.create_server(lambda: _Stream(self, None),
                                                    self.host, self.port)
        except OSError as exc:
            raise LinkError(f"cannot open {self.endpoint}: {exc}") from exc

    async def close(self) -> None:
        self._server.close()
        await super().close()


TransportFactory = Callable[..., Transport]
"""Makes the transport of an endpoint instead of its kind's class: called as
``make(endpoint, host, port, codec=, new_decoder=, tlog=)`` (gcs/io/mavlink/memory.py)."""


class Transports:
    """Opens one transport per distinct endpoint and closes them all (async context manager).

    ``make``, when given, makes every transport (an in-memory one in tests); the endpoint's
    kind still decides sharing and routing.
    """

    def __init__(self, gcs_system_id: int, signing_key: bytes | None,
                 tlog: TlogWriter | None, make: TransportFactory | None = None,
                 decode_ids: frozenset[int] | None = None) -> None:
        self._sys_id, self._key, self.tlog = gcs_system_id, signing_key, tlog
        self._make = make
        self._decode_ids = decode_ids
        """Message ids decoded in full (None: all); others are delivered as RawFrames."""
        self._open: dict[tuple[str, str, int], Transport] = {}
        self.seq_counters = SeqCounters()
        """The sequence numbers of the transports' codecs, in one array (the setpoint
        sender takes a tick's at once)."""

    def _codec(self) -> Codec:
        """A connection's decoder (it sends nothing)."""
        return Codec(self._sys_id, self._key, component=MAV_COMP_ID_MISSIONPLANNER,
                     decode_ids=self._decode_ids)

    async def get(self, endpoint: str, what: str) -> Transport:
        """The transport for ``endpoint``, opened on first use."""
        kind, host, port = parse_endpoint(endpoint, what)
        key = (kind, host, 0 if kind == "serial" else port)
        found = self._open.get(key)
        if found is not None:
            if kind == "serial" and found.port != port:
                raise ConfigError(f"{what}: {host} is opened at {found.port} baud by "
                                  f"{found.endpoint}, not {port}")
            return found
        args = (endpoint, host, port)
        codec = Codec(self._sys_id, self._key, component=MAV_COMP_ID_MISSIONPLANNER,
                      decode_ids=self._decode_ids, counters=self.seq_counters)
        kwargs: dict[str, Any] = {"codec": codec, "new_decoder": self._codec,
                                  "tlog": self.tlog}
        transport: Transport
        if self._make is not None:
            transport = self._make(*args, **kwargs)
        elif kind in ("udpin", "udpout"):
            transport = UdpTransport(*args, outbound=kind == "udpout", **kwargs)
        elif kind == "tcp":
            transport = TcpTransport(*args, **kwargs)
        elif kind == "tcpin":
            transport = TcpServerTransport(*args, **kwargs)
        else:
            transport = SerialTransport(*args, **kwargs)
        try:
            await transport.open()
        except LinkError as exc:
            raise LinkError(f"{what}: {exc}") from exc
        self._open[key] = transport
        return transport

    async def __aenter__(self) -> Transports:
        return self

    async def __aexit__(self, *exc: object) -> None:
        for transport in self._open.values():
            await transport.close()
        self._open.clear()


def link_stats(transports: list[Transport]) -> dict[str, Any]:
    """The run summary's ``link_stats``: per vehicle (by system id) and per endpoint."""
    vehicles: dict[str, Any] = {}
    endpoints: dict[str, Any] = {}
    for transport in transports:
        endpoints[transport.endpoint] = transport.record()
        for sys_id, route in transport.routes.items():
            vehicles[str(sys_id)] = {"endpoint": transport.endpoint,
                                     "peer": transport.peer_text(route), **asdict(route.stats)}
    return {"vehicles": dict(sorted(vehicles.items(), key=lambda kv: int(kv[0]))),
            "endpoints": endpoints}

