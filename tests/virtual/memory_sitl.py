"""sitl_mock's emulated autopilots on in-memory wires, on the event loop's (virtual) clock.

:class:`MemorySitl` is sitl_mock's :class:`~sitl_mock.server.SitlServer` (the same vehicles,
flavours, flight logic, physics and tick loop) with each vehicle's UDP socket replaced by one end
of a :class:`~gcs.io.mavlink.memory.MemoryWire`; the daemon's ``MemoryTransport`` is the other.
On a virtual-time loop (tests/virtual/virtual_loop.py) the server's tick loop, the daemon's loop
and every timeout share one virtual clock: a mission flies in a fraction of its duration, and no
overrun is possible.
"""

from __future__ import annotations

import asyncio
import contextlib
from collections.abc import AsyncIterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from drca_common.mavlink_codec import Codec
from gcs.io.mavlink.memory import MemoryNetwork, MemoryWire
from gcs.mission import load_mission
from gcs.mission.model import Mission
from gcs.settings import MocapSettings, Settings, VehicleSettings
from gcs.sim.networked import SIM_HOME, sim_fleet
from sitl_mock.cli import build_parser, config_from_args
from sitl_mock.config import ServerConfig
from sitl_mock.faults import FaultyLink
from sitl_mock.server import SitlServer, VehicleEndpoint
from tests.integration.zenoh_helpers import NO_ZENOH

GCS_ADDR = ("memory-gcs", 0)
"""The address the vehicles see the ground station at (one peer per wire)."""


def endpoint_of(sys_id: int) -> str:
    """The daemon's endpoint string for a vehicle; on a memory network only a name."""
    return f"udpout:127.0.0.1:{14600 + sys_id}"


class _WireSocket:
    """What VehicleEndpoint needs of an asyncio.DatagramTransport, over a MemoryWire."""

    def __init__(self, wire: MemoryWire, sys_id: int) -> None:
        self.wire, self.sys_id, self._closed = wire, sys_id, False

    def sendto(self, data: bytes, addr: Any = None) -> None:
        self.wire.to_gcs(data)

    def is_closing(self) -> bool:
        return self._closed

    def get_extra_info(self, name: str, default: Any = None) -> Any:
        return ("memory", self.sys_id) if name == "sockname" else default

    def close(self) -> None:
        self._closed = True
        self.wire.attach_vehicle(None)


class MemorySitl(SitlServer):
    """SitlServer whose vehicles talk over ``network``'s wires instead of UDP sockets."""

    def __init__(self, cfg: ServerConfig, network: MemoryNetwork) -> None:
        super().__init__(cfg)
        self.network = network

    async def _bind(self, loop: asyncio.AbstractEventLoop) -> None:
        cfg = self.cfg
        for i, (vc, vehicle) in enumerate(zip(cfg.vehicles, self.vehicles, strict=True)):
            link = FaultyLink(vc.faults, np.random.default_rng([cfg.seed, i]), loop)
            ep = VehicleEndpoint(self, vehicle, Codec(vc.sys_id, cfg.signing_key), link, None)
            wire = self.network.wire(endpoint_of(vc.sys_id))
            sock = _WireSocket(wire, vc.sys_id)
            ep.connection_made(sock)  # type: ignore[arg-type]
            wire.attach_vehicle(lambda data, ep=ep: ep.datagram_received(data, GCS_ADDR))
            self._stack.callback(sock.close)
            self._stack.callback(link.close)
            self.endpoints.append(ep)

    def wire(self, sys_id: int) -> MemoryWire:
        return self.network.wire(endpoint_of(sys_id))


def sitl_config(mission_path: Path, flags: Sequence[str] = ()) -> ServerConfig:
    """sitl-mock's own command line (its flags and checks) for the mission's vehicles."""
    args = build_parser().parse_args(
        ["--mission", str(mission_path), "--base-port", "0", "--gcs", "none",
         "--home", ",".join(repr(x) for x in SIM_HOME), *flags])
    return config_from_args(args)


def daemon_settings(mission: Mission, log_dir: Path, mocap_port: int | None = None,
                    **overrides: Any) -> Settings:
    """The daemon's settings for the mission's vehicles on memory endpoints; mocap from
    ``mocap_port`` (sitl_mock's emulator, ``memory_fleet(mocap_port=...)``) or none."""
    vehicles = tuple(VehicleSettings(v.sys_id, endpoint_of(v.sys_id)) for v in mission.vehicles)
    mocap = (MocapSettings(source="none") if mocap_port is None
             else MocapSettings(listen=f"127.0.0.1:{mocap_port}"))
    overrides.setdefault("zenoh", NO_ZENOH)    # telemetry is tested elsewhere, never on 7447
    overrides.setdefault("fleet", sim_fleet())
    return Settings(vehicles=vehicles, mocap=mocap, log_dir=log_dir, **overrides)


@contextlib.asynccontextmanager
async def memory_fleet(mission_path: Path, flags: Sequence[str] = (),
                       mocap_port: int | None = None
                       ) -> AsyncIterator[tuple[MemorySitl, MemoryNetwork, Mission]]:
    """sitl_mock's vehicles for the mission on a fresh memory network, running until exit.

    With ``mocap_port``, its mocap emulator publishes there: real loopback UDP, which the
    virtual loop polls on every turn (a loopback datagram is readable as soon as it is sent),
    stamped with the loop's clock.
    """
    network = MemoryNetwork()
    if mocap_port is not None:
        flags = (*flags, "--mocap", f"127.0.0.1:{mocap_port}")
    async with MemorySitl(sitl_config(mission_path, flags), network) as sitl:
        yield sitl, network, load_mission(mission_path)
