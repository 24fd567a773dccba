"""The daemon's flight log, written by a thread of its own so the control tick never waits on it.

Encoding one tick for Foxglove costs about one MCAP message per vehicle (≈ 3.3 ms at 100
vehicles on this machine with orjson, most of it mcap's own per-message work); the tick only
hands its arrays over. Records keep their order (one queue, one writer thread). ``close`` drains the
queue, so a clean stop loses nothing; a kill -9 loses what is queued plus the open chunk
(≤ 0.5 s). The arrays handed over must not be modified afterwards: each tick's are new.
"""

from __future__ import annotations

import logging
import queue
import sys
import threading
from pathlib import Path
from typing import Any

from gcs.log.flightlog import FlightLogWriter

log = logging.getLogger(__name__)

#: The interpreter's thread switch interval while a background log runs [s]: the loop thread
#: waits at most this long for the GIL the writer holds (Python's default is 5 ms).
SWITCH_INTERVAL_S = 0.0005
#: Ticks the queue holds before a tick record is dropped (counted) rather than block the loop.
QUEUE_TICKS = 500


class BackgroundFlightLog:
    """FlightLogWriter's interface (meta, tick, event, statustext, close) on a writer thread.

    ``rotate_every_s``: from the first tick, a new file every this many seconds of loop time,
    ``NAME.1.mcap``, ``NAME.2.mcap``, ... beside ``NAME.mcap``; each starts with the meta
    record and keeps the loop-time anchor, so each reads on its own (``read_log``) and their
    times line up. ``path`` is the file being written.
    """

    def __init__(self, path: str | Path, *, rotate_every_s: float | None = None,
                 **kwargs: Any) -> None:
        self._writer = FlightLogWriter(path, **kwargs)
        self.path = self.first_path = self._writer.path
        self._kwargs, self._meta = kwargs, None
        self.rotate_every_s, self.files = rotate_every_s, 1
        self._next_rotation_s: float | None = None
        self.dropped_ticks = 0
        self._queue: queue.Queue[tuple[str, tuple[Any, ...], dict[str, Any]] | None] = \
            queue.Queue()
        self._anchored = False
        self._old_interval = sys.getswitchinterval()
        sys.setswitchinterval(min(self._old_interval, SWITCH_INTERVAL_S))
        self._thread = threading.Thread(target=self._run, name="flight-log", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while (item := self._queue.get()) is not None:
            name, args, kwargs = item
            try:     # the writer is looked up here: a rotation replaces it on this thread
                method = self._rotate if name == "rotate" else getattr(self._writer, name)
                method(*args, **kwargs)
            except Exception:  # a log failure must never reach the loop
                log.exception("flight log: %s failed", name)

    def _submit(self, name: str, *args: Any, **kwargs: Any) -> None:
        self._queue.put((name, args, kwargs))

    def meta(self, record: dict[str, Any]) -> None:
        self._meta = record
        self._submit("meta", record)

    def _rotate(self, path: Path, t_s: float) -> None:
        """On the writer thread: close the file, open ``path`` (started at loop time ``t_s``)
        with the same anchor and meta."""
        old = self._writer
        old.close()
        kwargs = {k: v for k, v in self._kwargs.items() if k != "start_unix_ns"}
        self._writer = FlightLogWriter(path, anchor_unix_ns=old.anchor_unix_ns,
                                       start_unix_ns=old.unix_ns(t_s), **kwargs)
        if self._meta is not None:
            self._writer.meta(self._meta)

    def tick(self, t_s: float, record: dict[str, Any]) -> None:
        if not self._anchored:           # Unix time of loop time 0, taken on the loop's thread
            self._writer.unix_ns(t_s)
            self._anchored = True
        if self.rotate_every_s is not None:
            if self._next_rotation_s is None:
                self._next_rotation_s = t_s + self.rotate_every_s
            elif t_s >= self._next_rotation_s:
                self._next_rotation_s += self.rotate_every_s
                self.path = self.first_path.with_suffix(f".{self.files}.mcap")
                self.files += 1
                self._submit("rotate", self.path, t_s)
        if self._queue.qsize() > QUEUE_TICKS:
            self.dropped_ticks += 1
            return
        self._submit("tick", t_s, record)

    def event(self, t_s: float, kind: str, **fields: Any) -> None:
        self._submit("event", t_s, kind, **fields)

    def statustext(self, t_s: float, vehicle: int, severity: int | None, text: str) -> None:
        self._submit("statustext", t_s, vehicle, severity, text)

    def close(self) -> None:
        if not self._thread.is_alive():
            return
        self._queue.put(None)
        self._thread.join()
        self._writer.close()
        sys.setswitchinterval(self._old_interval)
        if self.dropped_ticks:
            log.warning("flight log: %d tick records dropped (the writer fell behind)",
                        self.dropped_ticks)

    def __enter__(self) -> BackgroundFlightLog:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
