"""The daemon's flight log, written by a thread of its own so the control tick never waits on it.

Encoding one tick for Foxglove costs about one MCAP message per vehicle (≈ 7 ms at 100 vehicles
on this machine, against 0.6 ms for the rest of the tick: BENCHMARKS.md); the tick only hands
its arrays over. Records keep their order (one queue, one writer thread). ``close`` drains the
queue, so a clean stop loses nothing; a kill -9 loses what is queued plus the open chunk
(≤ 0.5 s). The arrays handed over must not be modified afterwards: each tick's are new.
"""

from __future__ import annotations

import logging
import queue
import sys
import threading
from collections.abc import Callable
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
    """FlightLogWriter's interface (meta, tick, event, statustext, close) on a writer thread."""

    def __init__(self, path: str | Path, **kwargs: Any) -> None:
        self._writer = FlightLogWriter(path, **kwargs)
        self.path = self._writer.path
        self.dropped_ticks = 0
        self._queue: queue.Queue[tuple[Callable[..., None], tuple[Any, ...], dict[str, Any]]
                                 | None] = queue.Queue()
        self._anchored = False
        self._old_interval = sys.getswitchinterval()
        sys.setswitchinterval(min(self._old_interval, SWITCH_INTERVAL_S))
        self._thread = threading.Thread(target=self._run, name="flight-log", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while (item := self._queue.get()) is not None:
            method, args, kwargs = item
            try:
                method(*args, **kwargs)
            except Exception:  # a log failure must never reach the loop
                log.exception("flight log: %s failed", method.__name__)

    def _submit(self, method: Callable[..., None], *args: Any, **kwargs: Any) -> None:
        self._queue.put((method, args, kwargs))

    def meta(self, record: dict[str, Any]) -> None:
        self._submit(self._writer.meta, record)

    def tick(self, t_s: float, record: dict[str, Any]) -> None:
        if not self._anchored:           # Unix time of loop time 0, taken on the loop's thread
            self._writer.unix_ns(t_s)
            self._anchored = True
        if self._queue.qsize() > QUEUE_TICKS:
            self.dropped_ticks += 1
            return
        self._submit(self._writer.tick, t_s, record)

    def event(self, t_s: float, kind: str, **fields: Any) -> None:
        self._submit(self._writer.event, t_s, kind, **fields)

    def statustext(self, t_s: float, vehicle: int, severity: int | None, text: str) -> None:
        self._submit(self._writer.statustext, t_s, vehicle, severity, text)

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
