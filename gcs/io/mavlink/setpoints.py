"""The fleet's velocity setpoints at 50 Hz: one compiled call encodes them all and writes the
udpout ones (gcs.kernels.setpoint_numba).

A :class:`SetpointSender` serves a fixed list of links (the control loop's). What each tick
would otherwise gather from every link in Python (its direct socket, route, frame ids, codec,
counters and .tlog) is kept in arrays, rebuilt only when a link's socket or route changed: at
100 vehicles that gathering cost about as much as the rest of the send path outside the
syscalls (docs/daemon.md, "Where the tick's time goes").

A frame leaves one of three ways. A transport with a ``direct_fd`` (an open, unsigned udpout)
has it written by the kernel; a frame whose direct write failed (EAGAIN, a pending ICMP error)
then leaves through its transport, which queues it or reports the error. Another unsigned
transport (udpin, tcp, serial) sends the frame the kernel encoded. A signed link's frame packs
through pymavlink. A direct frame may overtake frames asyncio has queued on the same socket
(UDP keeps no order anyway).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING

import numpy as np

from gcs.io.mavlink.tlog import TlogWriter
from gcs.io.mavlink.transport import layout_version
from gcs.kernels.setpoint_numba import SIZE as FRAME_SIZE
from gcs.kernels.setpoint_numba import encode_send_rows

if TYPE_CHECKING:
    from gcs.io.mavlink.link import VehicleLink

Errors = list[tuple[int, Exception]]
"""(row, error) of every vehicle whose setpoint failed: one never stops the others'."""


class SetpointSender:
    """Velocity setpoints to rows of ``links``, one frame each per :meth:`send`.

    now_s: the clock :attr:`sent_s` is read on (the control loop's)."""

    def __init__(self, links: Sequence[VehicleLink],
                 now_s: Callable[[], float] = time.monotonic) -> None:
        self.links = list(links)
        self._now_s = now_s
        self._version = -1
        self.sent_s = float("nan")
        """When the last :meth:`send`'s last frame left [s; ``now_s``]: before its counters
        and .tlog records, which delay no setpoint."""

    def _refresh(self) -> None:
        """Rebuild the per-link arrays if a socket or a route changed since the last send
        (gcs.io.mavlink.transport.layout_version)."""
        if self._version == layout_version():
            return
        self._version, links = layout_version(), self.links
        # a link not entered (or left) is never sent to: nothing of its transport is read
        transports = [link.transport if link._route is not None else None for link in links]
        self._routed = np.array([t is not None for t in transports], bool)
        self._plan_fds = np.array([-1 if t is None else t.direct_fd for t in transports],
                                  np.int64)
        self._direct = self._routed & (self._plan_fds >= 0)
        ids = np.array([link.frame_ids for link in links], np.int64).reshape(-1, 3)
        self._src, self._comp, self._target = (np.ascontiguousarray(ids[:, j]) for j in range(3))
        codecs = [None if t is None else t.codec for t in transports]
        self._take_seq = [None if c is None else c.take_seq for c in codecs]
        seq_rows = [None if c is None else c.seq_row for c in codecs]
        entered = [r for r, t in zip(seq_rows, transports, strict=True) if t is not None]
        tables = {id(r[0]): r[0] for r in entered if r is not None}
        self._seq: np.ndarray | None = None
        """The links' codecs' sequence numbers, when they are rows of one table (the usual
        case: one Transports); else taken codec by codec. The kernel advances them in place,
        in row order, so links that share a codec get successive numbers."""
        if None not in entered and len(tables) == 1:
            self._seq = next(iter(tables.values())).seq
            self._seq_at = np.array([0 if r is None else r[1] for r in seq_rows], np.int64)
        self._stats = [link.stats for link in links]
        self._tlogs = [None if t is None else t.tlog for t in transports]
        logs = {id(t.tlog): t.tlog for t in transports if t is not None}
        self._tlog: TlogWriter | None = next(iter(logs.values())) if len(logs) == 1 else None
        self._one_tlog = len(logs) <= 1

    def send(self, rows: np.ndarray, vel_ned_m_s: np.ndarray) -> Errors:
        """A setpoint to each link ``rows`` names, (K,) indices, ``vel_ned_m_s`` (K, 3) [m/s;
        NED] one row each. Returns (index into ``rows``, error) for each that failed."""
        self._refresh()
        rows = np.asarray(rows, np.int64)
        stats, errors = self._stats, Errors()
        usual = bool(self._direct[rows].all())      # every udpout open: the usual tick
        if usual:
            at, picked = None, rows
        else:
            for i in rows.tolist():
                stats[i].setpoints += 1
            at = np.flatnonzero(self._direct[rows]
                                | self._through_transport(rows, vel_ned_m_s, errors))
            picked = rows[at]
            if not len(at):
                self.sent_s = self._now_s()
                return errors
        if self._seq is not None:
            seq, seq_at = self._seq, self._seq_at
        else:
            take_seq = self._take_seq
            seq = np.array([take_seq[i]() for i in picked.tolist()], np.int64)
            seq_at = np.zeros(len(self.links), np.int64)
            seq_at[picked] = np.arange(len(picked))
        frames, written = encode_send_rows(picked, self._plan_fds, seq, seq_at, self._src,
                                           self._comp, self._target,
                                           vel_ned_m_s if at is None else vel_ned_m_s[at])
        left = written == FRAME_SIZE
        if usual and left.all():
            self.sent_s = self._now_s()
            for i in rows.tolist():
                counters = stats[i]
                counters.setpoints += 1
                counters.sent += 1
            self._log(picked, frames)
            return errors
        if usual:
            at = np.arange(len(rows))
            for i in rows.tolist():
                stats[i].setpoints += 1
        assert at is not None
        for j, i in enumerate(picked.tolist()):
            if left[j]:
                stats[i].sent += 1
                continue
            link = self.links[i]                    # no socket, or its write failed
            try:
                assert link._route is not None
                if link.transport.send_frame(link._route, frames[j].tobytes()):
                    stats[i].sent += 1
            except Exception as exc:
                errors.append((int(at[j]), exc))
        self.sent_s = self._now_s()
        self._log(picked[left], frames[left])
        return errors

    def _through_transport(self, rows: np.ndarray, vel_ned_m_s: np.ndarray,
                           errors: Errors) -> np.ndarray:
        """(K,) the rows without a direct socket whose frame the kernel is to encode for
        their transport: not those whose transport cannot send now (dropped, counted), nor
        signed ones (packed and sent here), nor links not entered (nowhere to send)."""
        batch = np.zeros(len(rows), bool)
        for k in np.flatnonzero(~self._direct[rows] & self._routed[rows]).tolist():
            link = self.links[int(rows[k])]
            transport, route = link.transport, link._route
            assert route is not None
            try:
                if not transport.can_send(route):
                    continue
                codec = transport.codec
                if codec.signs:
                    msg = codec.velocity_message(link.sys_id, vel_ned_m_s[k])
                    if transport.send_frame(route, codec.encode_one(msg)):
                        link.stats.sent += 1
                    continue
            except Exception as exc:
                errors.append((k, exc))
                continue
            batch[k] = True
        return batch

    def _log(self, sent_rows: np.ndarray, frames: np.ndarray) -> None:
        """The .tlog records of the frames written directly: one ``write_frames`` per log
        (the Transports' one, in the daemon)."""
        if not len(sent_rows):
            return
        if self._one_tlog:
            if self._tlog is not None:
                self._tlog.write_frames(frames)
            return
        tlogs = [self._tlogs[i] for i in sent_rows.tolist()]
        for tlog in {id(t): t for t in tlogs if t is not None}.values():
            tlog.write_frames(frames[[t is tlog for t in tlogs]])


def send_velocities(links: Sequence[VehicleLink], vel_ned_m_s: np.ndarray) -> Errors:
    """A setpoint to each of ``links``, (K, 3) [m/s; NED] one row each, by a sender of their
    own (a loop keeps one :class:`SetpointSender` for its links)."""
    return SetpointSender(links).send(np.arange(len(links)), vel_ned_m_s)
