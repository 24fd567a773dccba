"""Raw MAVLink traffic log (.tlog, as MAVProxy and QGroundControl write it).

Each record is an 8-byte big-endian timestamp [µs since the Unix epoch, wall clock] followed by
the bytes of exactly one MAVLink frame (signature included), in both directions: every frame
the transports accepted and every frame they sent (gcs/io/mavlink/transport.py). pymavlink's
``mavlogdump.py`` and ``mavutil.mavlink_connection(path)`` read it. One file per run: an
existing file of the same name is replaced, never appended to. ``write`` only appends to memory
(it sits in the setpoint send path); ``flush_if_due`` writes the buffer to the file at most every
``flush_every_s`` and is called by the control loop after its setpoints are out; the
setpoints of a tick are one ``write_frames``.
"""

from __future__ import annotations

import struct
import time
from pathlib import Path
from typing import IO

import numpy as np

_STAMP = struct.Struct(">Q")


class TlogWriter:
    """Writes frames to a new .tlog file; ``close()`` (or the context manager) writes the rest."""

    def __init__(self, path: str | Path, flush_every_s: float = 0.5) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file: IO[bytes] = open(self.path, "wb")
        self._flush_every_s = flush_every_s
        self._last_flush = time.monotonic()
        self._pending: list[bytes] = []
        self.records = 0

    def write(self, frame: bytes) -> None:
        """One record: now, then one MAVLink frame."""
        self._pending.append(_STAMP.pack(int(time.time() * 1e6)))
        self._pending.append(frame)
        self.records += 1

    def write_frames(self, frames: np.ndarray) -> None:
        """(M, L) uint8: M records of one L-byte frame each, all stamped now."""
        records = np.empty((len(frames), _STAMP.size + frames.shape[1]), np.uint8)
        records[:, :_STAMP.size] = np.frombuffer(_STAMP.pack(int(time.time() * 1e6)), np.uint8)
        records[:, _STAMP.size:] = frames
        self._pending.append(records.tobytes())
        self.records += len(frames)

    def flush_if_due(self) -> None:
        """Write what is buffered if the last write is ``flush_every_s`` old."""
        now = time.monotonic()
        if now - self._last_flush >= self._flush_every_s:
            self.flush()
            self._last_flush = now

    def flush(self) -> None:
        if self._pending and not self._file.closed:
            self._file.write(b"".join(self._pending))
            self._file.flush()
        self._pending.clear()

    def close(self) -> None:
        if not self._file.closed:
            self.flush()
            self._file.close()

    def __enter__(self) -> TlogWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
