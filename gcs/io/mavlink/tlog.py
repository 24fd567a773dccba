"""Raw MAVLink traffic log (.tlog, as MAVProxy and QGroundControl write it).

Each record is an 8-byte big-endian timestamp [µs since the Unix epoch] followed by the raw
bytes of one datagram (one or more MAVLink frames), in both directions. Flushed every second.
"""

from __future__ import annotations

import struct
import time
from pathlib import Path
from typing import IO


class TlogWriter:
    """Appends datagrams to a .tlog file; ``close()`` (or the context manager) flushes."""

    def __init__(self, path: str | Path, flush_every_s: float = 1.0) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file: IO[bytes] = open(self.path, "ab")
        self._flush_every_s = flush_every_s
        self._last_flush = time.monotonic()
        self.records = 0

    def write(self, data: bytes) -> None:
        self._file.write(struct.pack(">Q", int(time.time() * 1e6)) + data)
        self.records += 1
        now = time.monotonic()
        if now - self._last_flush >= self._flush_every_s:
            self._file.flush()
            self._last_flush = now

    def close(self) -> None:
        if not self._file.closed:
            self._file.close()

    def __enter__(self) -> TlogWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
