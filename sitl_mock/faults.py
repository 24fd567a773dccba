"""Fault injection around one vehicle's UDP channel: loss, latency, command delay.

A wrapper, as skybrush's ``packet_loss`` option: the vehicle and the codec never know. Delays
are wall-clock seconds (the link is real even when the simulation runs faster). The
'self-velocity bug' is not here: it corrupts reported telemetry (telemetry.corrupt_velocity).
"""

from __future__ import annotations

import asyncio
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from sitl_mock.config import LinkFaults

Addr = tuple[str, int]
Sink = Callable[[bytes, Addr], None]


@dataclass(slots=True)
class LinkStats:
    """What the fault wrapper did to one link."""

    dropped_in: int = 0
    dropped_out: int = 0
    delayed: int = 0


class FaultyLink:
    """Applies LinkFaults to datagrams of one vehicle, in and out."""

    def __init__(self, faults: LinkFaults, rng: np.random.Generator,
                 loop: asyncio.AbstractEventLoop) -> None:
        self.faults = faults
        self.stats = LinkStats()
        self._rng = rng
        self._loop = loop
        self._pending: set[asyncio.TimerHandle] = set()
        self._in_delay_s = faults.latency_s + faults.command_delay_s
        self._out_delay_s = faults.latency_s

    def inbound(self, data: bytes, addr: Addr, deliver: Sink) -> None:
        """A datagram from a peer: maybe drop it, maybe deliver it later."""
        if self.faults.loss and self._rng.random() < self.faults.loss:
            self.stats.dropped_in += 1
            return
        self._pass(self._in_delay_s, deliver, data, addr)

    def outbound(self, data: bytes, addr: Addr, send: Sink) -> None:
        """A datagram to a peer: maybe drop it, maybe send it later."""
        if self.faults.loss and self._rng.random() < self.faults.loss:
            self.stats.dropped_out += 1
            return
        self._pass(self._out_delay_s, send, data, addr)

    def _pass(self, delay_s: float, sink: Sink, data: bytes, addr: Addr) -> None:
        if delay_s <= 0.0:
            sink(data, addr)
            return
        self.stats.delayed += 1
        handle: asyncio.TimerHandle | None = None

        def fire() -> None:
            self._pending.discard(handle)
            sink(data, addr)

        handle = self._loop.call_later(delay_s, fire)
        self._pending.add(handle)

    def close(self) -> None:
        """Drop everything still in flight."""
        for handle in self._pending:
            handle.cancel()
        self._pending.clear()
