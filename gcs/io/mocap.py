"""Mocap ingest: frames over UDP (docs/mocap.md) -> NED positions -> alpha-beta velocity.

This adapter is the only place that converts the mocap frame: pos_ned = R @ pos_mocap + offset,
with R and offset from the config. The filter runs on the frames' own timestamps (the real
frame-to-frame dt, gaps from dropped frames included); the age of each body is measured on the
ground station's clock from the frame's arrival. Latest value wins; bad datagrams are counted.
"""

from __future__ import annotations

import asyncio
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from drca_common.mocap_wire import decode_frame
from gcs.core.estimation import AlphaBetaFilter
from gcs.errors import LinkError
from gcs.settings import MocapSettings


@dataclass
class MocapStats:
    frames: int = 0
    bad_datagrams: int = 0
    dropped_frames: int = 0
    """Gaps in the frame counter."""
    unknown_bodies: int = 0


class MocapTracker:
    """NED state of the configured bodies, fed with decoded frames. Pure apart from ``now_s``."""

    def __init__(self, body_ids: list[int], settings: MocapSettings,
                 now_s: Callable[[], float]) -> None:
        self.body_ids = list(body_ids)
        self._index = {b: i for i, b in enumerate(self.body_ids)}
        self.rotation = np.array(settings.rotation, dtype=float)
        self.offset_m = np.array(settings.offset_m, dtype=float)
        self.filter = AlphaBetaFilter(len(body_ids))
        self.rx_t_s = np.full(len(body_ids), -np.inf)
        self.quat_wxyz = np.full((len(body_ids), 4), np.nan)
        """(N, 4) each body's newest attitude [w, x, y, z; body FLU -> mocap frame]."""
        self.stats = MocapStats()
        self._now_s = now_s
        self._last_frame: int | None = None
        self.last_rx_s = -np.inf
        """Arrival time of the newest frame [s; clock of now_s]."""

    def to_ned(self, pos_mocap_m: np.ndarray) -> np.ndarray:
        """(K, 3) mocap-frame positions -> NED [m]."""
        return pos_mocap_m @ self.rotation.T + self.offset_m

    def feed(self, data: bytes) -> None:
        try:
            frame = decode_frame(data)
        except ValueError:
            self.stats.bad_datagrams += 1
            return
        self.stats.frames += 1
        if self._last_frame is not None:
            gap = (frame.frame_number - self._last_frame - 1) & 0xFFFFFFFF
            self.stats.dropped_frames += gap if gap < 1000 else 0
        self._last_frame = frame.frame_number
        keep = frame.tracked & np.isfinite(frame.pos_m).all(axis=1)
        idx = np.array([self._index.get(int(b), -1) for b in frame.body_id[keep]], dtype=np.int64)
        self.stats.unknown_bodies += int(np.count_nonzero(idx < 0))
        known = idx >= 0
        pos = self.to_ned(frame.pos_m[keep][known])
        self.filter.update(idx[known], pos, frame.timestamp_us * 1e-6)
        self.quat_wxyz[idx[known]] = frame.quat_wxyz[keep][known]
        self.last_rx_s = self._now_s()
        self.rx_t_s[idx[known]] = self.last_rx_s

    def age_s(self) -> np.ndarray:
        """(N,) seconds since each body's last frame arrived (inf: never)."""
        return self._now_s() - self.rx_t_s


class _Protocol(asyncio.DatagramProtocol):
    def __init__(self, tracker: MocapTracker) -> None:
        self.tracker = tracker

    def datagram_received(self, data: bytes, addr: tuple[str, int]) -> None:
        self.tracker.feed(data)


class MocapReceiver:
    """Async context manager owning the UDP socket that feeds a MocapTracker."""

    def __init__(self, tracker: MocapTracker, listen: str) -> None:
        host, _, port = listen.rpartition(":")
        if not host or not port.isdigit():
            raise LinkError(f"mocap.listen: expected HOST:PORT, got {listen!r}")
        self.tracker = tracker
        self._addr = (host, int(port))
        self._transport: asyncio.DatagramTransport | None = None

    async def __aenter__(self) -> MocapReceiver:
        loop = asyncio.get_running_loop()
        try:
            self._transport, _ = await loop.create_datagram_endpoint(
                lambda: _Protocol(self.tracker), local_addr=self._addr)
        except OSError as exc:
            raise LinkError(f"mocap: cannot listen on {self._addr[0]}:{self._addr[1]}: "
                            f"{exc}") from exc
        return self

    @property
    def port(self) -> int:
        assert self._transport is not None
        return int(self._transport.get_extra_info("sockname")[1])

    async def __aexit__(self, *exc: object) -> None:
        if self._transport is not None:
            self._transport.close()
