"""The daemon's flight log, written by a process of its own so the control tick never waits on it.

Encoding one tick for Foxglove costs about one MCAP message per vehicle (≈ 3.3 ms at 100
vehicles on this machine with orjson, most of it mcap's own per-message work). On a thread of
the daemon's process that work held the interpreter's lock the loop needed: a mocap frame that
arrived while the writer ran waited for it (py-spy, 100 vehicles: the writer took 17 % of the
samples, as much as the tick itself). So the writer is a child process, ``python -m
gcs.log.background`` (a fresh interpreter: not a fork of a process with Zenoh's and asyncio's
threads, and not multiprocessing's spawn, which re-runs the parent's main module and fails
when it has none, e.g. a script on stdin). The tick only queues its arrays; a feeder thread
pickles each call and writes it, length-prefixed, to the child's stdin (the pipe write releases
the interpreter lock).

Records keep their order (one queue, one pipe, one writer). ``close`` drains the queue and
closes the pipe, so a clean stop loses nothing; a kill -9 of the daemon loses what is queued
plus the open chunk (≤ 0.5 s): the writer reads the end of the pipe, writes what it has and
closes the file. The writer ignores SIGINT and SIGTERM (a terminal's Ctrl-C and a service
manager's stop reach the whole process group): the daemon stops it once the loop has logged
its last record. The arrays handed over must not be modified afterwards: each tick's are new.
"""

from __future__ import annotations

import json
import logging
import pickle
import queue
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import IO, Any

from gcs.log.flightlog import FlightLogWriter

log = logging.getLogger(__name__)

#: Ticks the queue holds before a tick record is dropped (counted) rather than grow without end.
QUEUE_TICKS = 500
#: How long ``close`` waits for the writer to drain [s] before it is terminated.
CLOSE_TIMEOUT_S = 60.0
_Item = tuple[str, tuple[Any, ...], dict[str, Any]] | None
_LENGTH = 8       # bytes of each pickled call's length prefix (big-endian)


def _calls(stream: IO[bytes]) -> Iterator[tuple[str, tuple[Any, ...], dict[str, Any]]]:
    """The pickled calls on ``stream`` until its end (or a cut-off last one)."""
    while len(head := stream.read(_LENGTH)) == _LENGTH:
        body = stream.read(int.from_bytes(head, "big"))
        if len(body) < int.from_bytes(head, "big"):
            return
        yield pickle.loads(body)


def _serve(stream: IO[bytes], path: str, kwargs: dict[str, Any]) -> None:
    """The writer process: apply every call from the pipe to the writer, in order."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    writer = FlightLogWriter(path, **kwargs)
    meta: dict[str, Any] | None = None
    for name, args, fields in _calls(stream):
        try:
            if name == "meta":
                meta = args[0]
            if name == "rotate":                 # close the file, open the next: same anchor
                writer = _rotate(writer, kwargs, meta, *args)
            else:
                getattr(writer, name)(*args, **fields)
        except Exception:  # one record's failure must not stop the others
            log.exception("flight log: %s failed", name)
    writer.close()


def _rotate(old: FlightLogWriter, kwargs: dict[str, Any], meta: dict[str, Any] | None,
            path: str, t_s: float) -> FlightLogWriter:
    old.close()
    rest = {k: v for k, v in kwargs.items() if k not in ("start_unix_ns", "anchor_unix_ns")}
    new = FlightLogWriter(path, anchor_unix_ns=old.anchor_unix_ns,
                          start_unix_ns=old.unix_ns(t_s), **rest)
    if meta is not None:
        new.meta(meta)
    return new


class BackgroundFlightLog:
    """FlightLogWriter's interface (meta, tick, event, statustext, close) on a writer process.

    ``rotate_every_s``: from the first tick, a new file every this many seconds of loop time,
    ``NAME.1.mcap``, ``NAME.2.mcap``, ... beside ``NAME.mcap``; each starts with the meta
    record and keeps the loop-time anchor, so each reads on its own (``read_log``) and their
    times line up. ``path`` is the file being written.
    """

    def __init__(self, path: str | Path, *, rotate_every_s: float | None = None,
                 **kwargs: Any) -> None:
        self.path = self.first_path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        start_ns, anchor_ns = kwargs.get("start_unix_ns"), kwargs.get("anchor_unix_ns")
        self._anchor_ns: int | None = anchor_ns if anchor_ns is not None else start_ns
        """Unix ns of loop time 0, as FlightLogWriter takes it: given, or at the first record
        with a loop time (taken here, on the loop's thread, not when the writer gets to it)."""
        kwargs["start_unix_ns"] = time.time_ns() if start_ns is None else start_ns
        kwargs["anchor_unix_ns"] = self._anchor_ns or kwargs["start_unix_ns"]   # until told
        self.rotate_every_s, self.files = rotate_every_s, 1
        self._next_rotation_s: float | None = None
        self.dropped_ticks = 0
        self._queue: queue.Queue[_Item] = queue.Queue()
        self._process = subprocess.Popen(
            [sys.executable, "-m", "gcs.log.background", str(self.path), json.dumps(kwargs)],
            stdin=subprocess.PIPE)
        self._feeder = threading.Thread(target=self._feed, name="flight-log-feeder",
                                        daemon=True)
        self._feeder.start()
        self._closed = False

    def _feed(self) -> None:
        """On the feeder thread: pickle each queued call onto the writer's stdin, in order."""
        pipe = self._process.stdin
        assert pipe is not None
        try:
            while (item := self._queue.get()) is not None:
                data = pickle.dumps(item, protocol=pickle.HIGHEST_PROTOCOL)
                pipe.write(len(data).to_bytes(_LENGTH, "big") + data)
        except (OSError, ValueError):    # the writer died: what follows is lost (logged)
            log.exception("flight log: the writer process is gone")
        finally:
            try:
                pipe.close()
            except OSError:
                pass

    def _submit(self, name: str, *args: Any, **fields: Any) -> None:
        self._queue.put((name, args, fields))

    def _anchor(self, t_s: float) -> None:
        if self._anchor_ns is None:
            self._anchor_ns = time.time_ns() - round(t_s * 1e9)
            self._submit("anchor_at", self._anchor_ns)

    def meta(self, record: dict[str, Any]) -> None:
        self._submit("meta", record)

    def tick(self, t_s: float, record: dict[str, Any]) -> None:
        self._anchor(t_s)
        if self.rotate_every_s is not None:
            if self._next_rotation_s is None:
                self._next_rotation_s = t_s + self.rotate_every_s
            elif t_s >= self._next_rotation_s:
                self._next_rotation_s += self.rotate_every_s
                self.path = self.first_path.with_suffix(f".{self.files}.mcap")
                self.files += 1
                self._submit("rotate", str(self.path), t_s)
        if self._queue.qsize() > QUEUE_TICKS:
            self.dropped_ticks += 1
            return
        self._submit("tick", t_s, record)

    def event(self, t_s: float, kind: str, **fields: Any) -> None:
        self._anchor(t_s)
        self._submit("event", t_s, kind, **fields)

    def statustext(self, t_s: float, vehicle: int, severity: int | None, text: str) -> None:
        self._anchor(t_s)
        self._submit("statustext", t_s, vehicle, severity, text)

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        self._queue.put(None)
        self._feeder.join()                       # everything handed over is in the pipe
        try:
            code = self._process.wait(CLOSE_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            log.error("flight log: the writer did not finish within %.0f s; stopped",
                      CLOSE_TIMEOUT_S)
            self._process.kill()
            code = self._process.wait()
        if code:
            log.error("flight log: the writer exited with code %s", code)
        if self.dropped_ticks:
            log.warning("flight log: %d tick records dropped (the writer fell behind)",
                        self.dropped_ticks)

    def __enter__(self) -> BackgroundFlightLog:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


if __name__ == "__main__":      # the writer process: python -m gcs.log.background PATH KWARGS
    _serve(sys.stdin.buffer, sys.argv[1], json.loads(sys.argv[2]))
