"""Mocap ingest: frames over UDP (docs/mocap.md) -> NED positions -> alpha-beta velocity.

This adapter is the only place that converts the mocap frame: pos_ned = R @ pos_mocap + offset,
with R and offset from the config. The filter runs on the frames' own timestamps (the real
frame-to-frame dt, gaps from dropped frames included); the age of each body is measured on the
ground station's clock from the frame's arrival. Latest value wins; bad datagrams are counted.

Every frame is checked before it is used (docs/mocap.md, "What is rejected"): its timestamp
against the sender's clock as this receiver has learnt it (a frame stamped in the future or far
in the past is dropped: one such frame must not freeze the filter, whose dt would go negative for
every later frame), and every body's NED position against the plausibility gate (finite, inside
the volume, no jump the speed limit forbids). A body's age counts only frames actually used.
"""

from __future__ import annotations

import asyncio
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from drca_common.mocap_wire import decode_frame, decode_header
from gcs.core.estimation import AlphaBetaFilter
from gcs.core.plausibility import Plausibility
from gcs.errors import LinkError
from gcs.kernels import mocap_numba
from gcs.settings import MocapSettings


@dataclass
class MocapStats:
    frames: int = 0
    bad_datagrams: int = 0
    dropped_frames: int = 0
    """Gaps in the frame counter."""
    unknown_bodies: int = 0
    future_frames: int = 0
    """Frames stamped later than the sender's clock can be (dropped)."""
    late_frames: int = 0
    """Frames stamped too far in the past (delayed, replayed or reordered; dropped)."""
    clock_resyncs: int = 0
    """Times the sender's clock was learnt anew (it restarted: a run of consistent frames)."""
    implausible_bodies: int = 0
    """Body samples the plausibility gate refused (dropped)."""


#: Mocap is millimetre-precise: a body may jump no more than the speed limit allows plus 5 cm
#: (a marker swap farther than that is refused until the time since the last sample allows it).
MOCAP_PLAUSIBILITY = Plausibility(jump_slack_m=0.05)
#: A frame may be stamped this much later than the learnt sender clock allows [s] (jitter).
FUTURE_TOLERANCE_S = 0.05
#: ... and this much earlier (a frame older than the mocap timeout is useless anyway) [s].
LATE_TOLERANCE_S = 0.25
#: Consecutive mutually consistent out-of-clock frames after which the sender's clock is
#: learnt anew (the mocap system restarted); 0.5 s at 100 Hz.
RESYNC_FRAMES = 50


class MocapTracker:
    """NED state of the configured bodies, fed with decoded frames. Pure apart from ``now_s``
    and the ``on_frame_used`` hook."""

    def __init__(self, body_ids: list[int], settings: MocapSettings,
                 now_s: Callable[[], float], plausibility: Plausibility | None = None) -> None:
        self.body_ids = list(body_ids)
        self._index = {b: i for i, b in enumerate(self.body_ids)}
        self.rotation = np.array(settings.rotation, dtype=float)
        self.offset_m = np.array(settings.offset_m, dtype=float)
        self.filter = AlphaBetaFilter(len(body_ids))
        self.rx_t_s = np.full(len(body_ids), -np.inf)
        self.late_s = np.zeros(len(body_ids))
        """(N,) how much later than the learnt sender clock each body's last frame arrived [s]:
        its measurement was this much older than its arrival (a delayed network or sender)."""
        self.quat_wxyz = np.full((len(body_ids), 4), np.nan)
        """(N, 4) each body's newest attitude [w, x, y, z; body FLU -> mocap frame]."""
        self.stats = MocapStats()
        self._now_s = now_s
        self._last_frame: int | None = None
        self.last_rx_s = -np.inf
        """Arrival time of the newest frame used [s; clock of now_s]."""
        self.on_frame_used: Callable[[], None] | None = None
        """Called (inside ``feed``, so inside the datagram's callback) when a frame updated at
        least one body: ``[gcs] tick_source = "mocap"`` runs the tick from it."""
        self.plausibility = plausibility or MOCAP_PLAUSIBILITY
        self._offset_s: float | None = None
        """Arrival time minus frame time, smallest seen: the sender's clock as learnt [s]."""
        self._outliers: list[float] = []
        """Offsets of the current run of out-of-clock frames (for a resync)."""

    def to_ned(self, pos_mocap_m: np.ndarray) -> np.ndarray:
        """(K, 3) mocap-frame positions -> NED [m]."""
        pos_ned_m: np.ndarray = pos_mocap_m @ self.rotation.T + self.offset_m
        return pos_ned_m

    def _clock_ok(self, rx_s: float, frame_t_s: float) -> bool:
        """Whether a frame's timestamp fits the sender's clock; learns and relearns that clock."""
        offset = rx_s - frame_t_s
        if self._offset_s is None or not np.isfinite(self._offset_s):
            self._offset_s = offset
            return True
        if offset < self._offset_s - FUTURE_TOLERANCE_S:
            self.stats.future_frames += 1
        elif offset > self._offset_s + LATE_TOLERANCE_S:
            self.stats.late_frames += 1
        else:
            self._offset_s = min(self._offset_s, offset)
            self._outliers.clear()
            return True
        run = self._outliers
        if run and abs(offset - run[0]) > FUTURE_TOLERANCE_S + LATE_TOLERANCE_S:
            run.clear()
        run.append(offset)
        if len(run) >= RESYNC_FRAMES:
            self._offset_s = min(run)
            run.clear()
            self.stats.clock_resyncs += 1
        return False

    def feed(self, data: bytes) -> None:
        """One datagram: its arrival is taken first (the decoding counts in its age)."""
        rx_s = self._now_s()
        try:
            header = decode_header(data)
        except ValueError:
            self.stats.bad_datagrams += 1
            return
        self.stats.frames += 1
        frame_t_s = header.timestamp_us * 1e-6
        if not self._clock_ok(rx_s, frame_t_s):
            return
        if self._last_frame is not None:
            gap = (header.frame_number - self._last_frame - 1) & 0xFFFFFFFF
            self.stats.dropped_frames += gap if gap < 1000 else 0
        self._last_frame = header.frame_number
        assert self._offset_s is not None                    # learnt by _clock_ok
        if not self._use_bodies(data, frame_t_s, rx_s,
                                max(rx_s - frame_t_s - self._offset_s, 0.0)):
            return
        self.last_rx_s = rx_s
        if self.on_frame_used is not None:
            self.on_frame_used()

    def _use_bodies(self, data: bytes, frame_t_s: float, rx_s: float, late_s: float) -> bool:
        """Fold the bodies of a checked datagram into the state: each tracked, finite,
        configured and plausible one updates the filter, its attitude, arrival and lateness.
        Whether any did. (gcs/kernels/mocap_numba.py compiles it.)"""
        frame = decode_frame(data)
        keep = frame.tracked & np.isfinite(frame.pos_m).all(axis=1)
        idx = np.array([self._index.get(int(b), -1) for b in frame.body_id[keep]], dtype=np.int64)
        self.stats.unknown_bodies += int(np.count_nonzero(idx < 0))
        known = idx >= 0
        idx = idx[known]
        with np.errstate(over="ignore", invalid="ignore"):
            pos = self.to_ned(frame.pos_m[keep][known].astype(float))
        quat = frame.quat_wxyz[keep][known]
        gate = self.plausibility
        ok = gate.position_ok(pos) & gate.jump_ok(pos, np.where(
            self.filter.initialized[idx, None], self.filter.pos_m[idx], np.nan),
            frame_t_s - self.filter.t_s[idx])
        self.stats.implausible_bodies += int(np.count_nonzero(~ok))
        idx, pos, quat = idx[ok], pos[ok], quat[ok]
        if idx.size == 0:
            return False
        self.filter.update(idx, pos, frame_t_s)
        self.quat_wxyz[idx] = quat
        self.rx_t_s[idx] = rx_s
        self.late_s[idx] = late_s
        return True

    def age_s(self) -> np.ndarray:
        """(N,) seconds since each body's last frame arrived (inf: never)."""
        age_s: np.ndarray = self._now_s() - self.rx_t_s
        return age_s

    def measurement_age_s(self) -> np.ndarray:
        """(N,) seconds since each body's last frame was measured: its arrival age plus how
        late it arrived (inf: never)."""
        age_s: np.ndarray = self.age_s() + self.late_s
        return age_s


class CompiledMocapTracker(MocapTracker):
    """:class:`MocapTracker` with the bodies folded in by one compiled pass
    (gcs/kernels/mocap_numba.py): the daemon's where its DRCA kernel is numba."""

    def __init__(self, body_ids: list[int], settings: MocapSettings,
                 now_s: Callable[[], float], plausibility: Plausibility | None = None) -> None:
        super().__init__(body_ids, settings, now_s, plausibility)
        self._row_of = np.full(mocap_numba.BODY_IDS, -1, np.int64)
        for body_id, row in self._index.items():
            if 0 <= body_id < mocap_numba.BODY_IDS:     # no frame can name another
                self._row_of[body_id] = row
        self._rot = np.ascontiguousarray(self.rotation, np.float64)
        self._off = np.ascontiguousarray(self.offset_m, np.float64)
        self._limits = self.plausibility.limits()
        f = self.filter
        assert f.beta is not None
        self._gains = np.array([f.alpha, f.beta, f.min_dt_s, f.reset_after_s])
        self._counts = np.zeros(2, np.int64)

    def _use_bodies(self, data: bytes, frame_t_s: float, rx_s: float, late_s: float) -> bool:
        counts, f = self._counts, self.filter
        counts[:] = 0
        used = mocap_numba.use_bodies(data, self._row_of, self._rot, self._off, self._limits,
                                      frame_t_s, f.pos_m, f.vel_m_s, f.t_s, self._gains,
                                      self.quat_wxyz, self.rx_t_s, self.late_s, rx_s, late_s,
                                      counts)
        self.stats.unknown_bodies += int(counts[0])
        self.stats.implausible_bodies += int(counts[1])
        return used > 0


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
