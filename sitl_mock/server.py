"""asyncio UDP endpoints (one socket per vehicle) and the fleet tick loop.

Vehicle ``s`` binds ``host:base_port + s - 1`` and talks MAVLink 2 there: it answers every
peer it has heard a valid frame from and, with ``gcs`` configured, pushes telemetry to the GCS
address from the start (as PX4 SITL pushes to 14540 + instance). pymavlink is only the codec
(drca_common/mavlink_codec.py, shared with the ground station); vehicle.py and fleet.py are pure;
this module owns sockets, clock and tasks.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import socket
import time
from collections import OrderedDict
from collections.abc import Callable
from dataclasses import replace
from typing import BinaryIO

import numpy as np

from drca_common import truth_log
from drca_common.mavlink_codec import Codec
from sitl_mock.config import ServerConfig
from sitl_mock.faults import Addr, FaultyLink
from sitl_mock.fleet import fleet_for
from sitl_mock.mocap import MocapPublisher
from sitl_mock.vehicle import Msg, Vehicle

log = logging.getLogger(__name__)
MAX_PEERS = 8
"""Peers remembered per vehicle (least recently heard forgotten first)."""
TELEMETRY_CHUNK = 16
"""Vehicles whose telemetry a tick sends before it yields to the event loop: at 100 vehicles
the whole tick took about 11 ms of Python, and a mocap frame due in it (every 10 ms) left only
after it, so under load the emulator published at 40 Hz instead of 100 (bench/loop_latency.py).
A real mocap system runs beside the vehicles, not after them."""


def resolve(host: str, port: int) -> Addr:
    """(IPv4 address, port): resolved once, so sendto never does a DNS lookup."""
    return (socket.gethostbyname(host), port)


class VehicleEndpoint(asyncio.DatagramProtocol):
    """The UDP side of one vehicle."""

    def __init__(self, server: SitlServer, vehicle: Vehicle, codec: Codec, link: FaultyLink,
                 gcs: Addr | None) -> None:
        self.server, self.vehicle, self.codec, self.link = server, vehicle, codec, link
        self.gcs = gcs
        self.peers: OrderedDict[Addr, None] = OrderedDict()
        self.transport: asyncio.DatagramTransport | None = None
        self.send_errors = 0
        self.tx_datagrams = 0

    @property
    def port(self) -> int:
        """The bound UDP port."""
        assert self.transport is not None
        return int(self.transport.get_extra_info("sockname")[1])

    def connection_made(self, transport: asyncio.BaseTransport) -> None:
        self.transport = transport  # type: ignore[assignment]

    def datagram_received(self, data: bytes, addr: Addr) -> None:
        self.link.inbound(data, addr, self._deliver)

    def error_received(self, exc: Exception) -> None:
        self.send_errors += 1  # e.g. ICMP port unreachable: nobody listens at the GCS port yet

    def _deliver(self, data: bytes, addr: Addr) -> None:
        messages = self.codec.decode(data)
        if not messages:
            return
        self.peers[addr] = None
        self.peers.move_to_end(addr)
        if len(self.peers) > MAX_PEERS:
            self.peers.popitem(last=False)
        t_s = self.server.now_s()
        replies: list[Msg] = []
        for msg in messages:
            replies += self.vehicle.handle(msg, t_s)
        if replies:
            self.link.outbound(self.codec.encode(replies), addr, self._sendto)

    def broadcast(self, messages: list[Msg]) -> None:
        """Send telemetry to the GCS target and to every peer heard."""
        data = self.codec.encode(messages)
        if self.gcs is not None:
            self.link.outbound(data, self.gcs, self._sendto)
        for peer in self.peers:
            if peer != self.gcs:
                self.link.outbound(data, peer, self._sendto)

    def _sendto(self, data: bytes, addr: Addr) -> None:
        if self.transport is not None and not self.transport.is_closing():
            self.transport.sendto(data, addr)
            self.tx_datagrams += 1


def _returning(ep: VehicleEndpoint) -> Callable[[], VehicleEndpoint]:
    """The protocol factory of one vehicle's socket."""
    return lambda: ep


class SitlServer:
    """Async context manager: binds every vehicle, runs the tick loop (and mocap) until exit."""

    def __init__(self, cfg: ServerConfig) -> None:
        self.cfg = cfg
        self.vehicles = [Vehicle(v, cfg.home, seed=cfg.seed) for v in cfg.vehicles]
        self.fleet = fleet_for([v.real for v in self.vehicles],
                               [v.start_ned_m for v in cfg.vehicles], cfg.quad)
        self.endpoints: list[VehicleEndpoint] = []
        self.ticks = 0
        self.overruns = 0
        self.mocap: MocapPublisher | None = None
        self._t0 = 0.0
        self._loop: asyncio.AbstractEventLoop | None = None
        self._runner: asyncio.Task[None] | None = None
        self._stack = contextlib.AsyncExitStack()
        self._truth: BinaryIO | None = None
        self._state_loop_t = 0.0
        """Loop time of the newest physics state (a mocap frame carries it to its own time)."""

    # --------------------------------------------------------------- lifecycle
    async def __aenter__(self) -> SitlServer:
        self._loop = loop = asyncio.get_running_loop()
        try:
            await self._bind(loop)
            if self.cfg.truth_log is not None:
                self._truth = self._stack.enter_context(open(self.cfg.truth_log, "wb"))
            if self.cfg.mocap is not None:
                ids = np.array([v.sys_id for v in self.cfg.vehicles])
                mocap_cfg = self.cfg.mocap
                target = resolve(*mocap_cfg.target)
                self.mocap = await self._stack.enter_async_context(
                    MocapPublisher(replace(mocap_cfg, target=target), ids, self._snapshot,
                                   self.cfg.speedup))
        except BaseException:
            await self._stack.aclose()
            raise
        self._t0, t0_unix_s = loop.time(), time.time()
        self._state_loop_t = self._t0
        if self._truth is not None:     # before the first tick writes a record
            truth_log.write_header(self._truth, [v.sys_id for v in self.cfg.vehicles],
                                   t0_unix_s=t0_unix_s, speedup=self.cfg.speedup)
        self._runner = loop.create_task(self._run(), name="sitl_mock")
        return self

    async def _bind(self, loop: asyncio.AbstractEventLoop) -> None:
        cfg = self.cfg
        for i, (vc, vehicle) in enumerate(zip(cfg.vehicles, self.vehicles, strict=True)):
            codec = Codec(vc.sys_id, cfg.signing_key)
            link = FaultyLink(vc.faults, np.random.default_rng([cfg.seed, i]), loop)
            gcs = cfg.gcs_target(vc.sys_id)
            ep = VehicleEndpoint(self, vehicle, codec, link,
                                 None if gcs is None else resolve(*gcs))
            transport, _ = await loop.create_datagram_endpoint(
                _returning(ep), local_addr=(cfg.host, cfg.vehicle_port(vc.sys_id)))
            self._stack.callback(transport.close)
            self._stack.callback(link.close)
            self.endpoints.append(ep)

    async def __aexit__(self, *exc: object) -> None:
        if self._runner is not None:
            self._runner.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await self._runner
            self._runner = None
        await self._stack.aclose()

    async def wait(self) -> None:
        """Until the tick loop ends (it only ends by failing or being cancelled)."""
        assert self._runner is not None
        await asyncio.shield(self._runner)

    async def _run(self) -> None:
        async with asyncio.TaskGroup() as tg:
            tg.create_task(self._tick_loop())
            if self.mocap is not None:
                tg.create_task(self.mocap.run())

    # -------------------------------------------------------------------- time
    def now_s(self) -> float:
        """Simulation time since start [s]."""
        assert self._loop is not None
        return (self._loop.time() - self._t0) * self.cfg.speedup

    @property
    def ports(self) -> list[int]:
        """Bound UDP port of each vehicle, in config order."""
        return [ep.port for ep in self.endpoints]

    def vehicle(self, sys_id: int) -> Vehicle:
        """Vehicle by system id."""
        return next(v for v in self.vehicles if v.sys_id == sys_id)

    # -------------------------------------------------------------------- tick
    async def _tick_loop(self) -> None:
        loop = asyncio.get_running_loop()
        period = 1.0 / self.cfg.tick_hz
        deadline = loop.time()
        last_t = self.now_s()
        while True:
            t_s = self.now_s()
            dt_s = t_s - last_t
            self.step(t_s, dt_s)
            last_t = t_s
            deadline += period
            now = loop.time()
            if deadline < now:  # overrun: skip the missed ticks rather than pile them up
                self.overruns += 1
                deadline = now + period
            # the next deadline is set before the telemetry yields: whatever runs meanwhile
            # (a mocap frame, setpoints, another process's stall) delays no tick but its own
            for first in range(0, len(self.vehicles), TELEMETRY_CHUNK):
                self.telemetry(t_s, dt_s, first, first + TELEMETRY_CHUNK)
                await asyncio.sleep(0)    # the mocap frame that falls due goes out on time
            await asyncio.sleep(max(deadline - loop.time(), 0.0))

    def step(self, t_s: float, dt_s: float) -> None:
        """Step the fleet's physics by dt_s (to simulation time t_s)."""
        self.ticks += 1
        vehicles = self.vehicles
        fleet = self.fleet
        guidance = np.array([v.flight.guidance for v in vehicles], dtype=float)
        armed = np.array([v.flight.armed for v in vehicles], dtype=bool)
        fleet.step(guidance, armed, dt_s)
        self._state_loop_t = self._t0 + t_s / self.cfg.speedup    # the loop time of t_s
        if self._truth is not None:
            truth_log.write_record(self._truth, t_s, fleet.state.pos_ned_m)

    def telemetry(self, t_s: float, dt_s: float, first: int, end: int) -> None:
        """Let vehicles [first, end) take the new state and send the telemetry that is due
        (the tick loop does the fleet in chunks, TELEMETRY_CHUNK)."""
        fleet, s, rows_of = self.fleet, self.fleet.state, slice(first, end)
        rows = zip(self.vehicles[rows_of], self.endpoints[rows_of],
                   s.pos_ned_m[rows_of].tolist(), s.vel_ned_m_s[rows_of].tolist(),
                   fleet.roll_rad[rows_of].tolist(), fleet.pitch_rad[rows_of].tolist(),
                   fleet.yaw_rad[rows_of].tolist(), fleet.yaw_rate_rad_s[rows_of].tolist(),
                   s.on_ground[rows_of].tolist(), fleet.thrust_ratio[rows_of].tolist(),
                   strict=True)
        for v, ep, pos, vel, roll, pitch, yaw, yaw_rate, ground, thrust in rows:
            messages = v.tick(t_s, dt_s, pos, vel, roll, pitch, yaw, yaw_rate, ground, thrust)
            if messages:
                ep.broadcast(messages)

    def _snapshot(self) -> tuple[float, np.ndarray, np.ndarray, np.ndarray, np.ndarray,
                                 np.ndarray]:
        f = self.fleet
        return (self._state_loop_t, f.state.pos_ned_m, f.state.vel_ned_m_s, f.roll_rad,
                f.pitch_rad, f.yaw_rad)

    # ------------------------------------------------------------------- stats
    def stats(self) -> dict[int, dict[str, int]]:
        """Every counter of every vehicle, by system id."""
        out = {}
        for v, ep in zip(self.vehicles, self.endpoints, strict=True):
            row: dict[str, int] = {}
            for part in (ep.codec.stats, v.stats, v.flight.stats, ep.link.stats):
                row.update({k: getattr(part, k) for k in part.__slots__})
            row["send_errors"], row["tx_datagrams"] = ep.send_errors, ep.tx_datagrams
            out[v.sys_id] = row
        return out
