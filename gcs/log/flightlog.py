"""The flight log: MCAP with JSON messages, written continuously and readable after a crash.

Channels (JSON message encoding, JSON-Schema schemas; Foxglove opens the file as it is):

* ``/drca/meta``   once, first: mission name and text, parameters, vehicles, the active avoidance
  algorithms and command path, software version.
* ``/drca/tick``   every control tick: one message holding every vehicle's row (see TICK_FIELDS).
* ``/drca/event``  discrete events (conflict entered/left, separation below d_sep, link, ...).

The writer does not chunk: each message goes straight to the file, and the file is flushed at
least every ``flush_every_s`` of log time, so a ``kill -9`` loses at most that much. A file
without its footer (a crash) reads back up to its last complete record. docs/flight_log.md
describes every field.
"""

from __future__ import annotations

import json
import math
import struct
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

import numpy as np
from mcap.exceptions import McapError
from mcap.reader import StreamReader
from mcap.records import Channel, Message, Schema
from mcap.writer import CompressionType, Writer

from gcs.errors import LogFormatError

#: Per-vehicle arrays of a tick record: name -> trailing shape.
TICK_FIELDS: dict[str, tuple[int, ...]] = {
    "pos_ned_m": (3,),
    "vel_ned_m_s": (3,),
    "vel_des_ned_m_s": (3,),
    "u_d_ne_m_s2": (2,),
    "u_ne_m_s2": (2,),
    "dv_add_ned_m_s": (3,),
    "setpoint_vel_ned_m_s": (3,),
    "setpoint_acc_ned_m_s2": (3,),
    "p_plus": (2,),
    "p_minus": (2,),
    "in_bound": (),
    "conflict": (),
    "collision": (),
    "present": (),
    "age_s": (),
}
#: Per-vehicle string columns of a tick record.
TICK_LABELS = ("mode", "phase", "source")

_SCHEMA = json.dumps({"type": "object"}).encode()


def _jsonable(value: Any) -> Any:
    """numpy arrays to nested lists with NaN/inf as null (strict JSON)."""
    if isinstance(value, np.ndarray):
        if value.dtype == bool:
            return value.tolist()
        arr = np.round(value.astype(float), 6)
        return np.where(np.isfinite(arr), arr, None).tolist()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


class FlightLogWriter:
    """Append-only MCAP flight log. Use as a context manager."""

    def __init__(self, path: str | Path, *, flush_every_s: float = 0.5) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file: IO[bytes] = open(self.path, "wb")
        self._writer = Writer(self._file, use_chunking=False, compression=CompressionType.NONE,
                              use_statistics=True)
        self._writer.start(profile="", library="drca-gcs")
        schema = self._writer.register_schema("drca.Record", "jsonschema", _SCHEMA)
        self._channels = {
            topic: self._writer.register_channel(topic, "json", schema)
            for topic in ("/drca/meta", "/drca/tick", "/drca/event")
        }
        self._seq = 0
        self._flush_every_s = flush_every_s
        self._last_flush_s = -math.inf
        self._closed = False

    def _write(self, topic: str, t_s: float, record: dict[str, Any]) -> None:
        data = json.dumps({k: _jsonable(v) for k, v in record.items()},
                          separators=(",", ":"), allow_nan=False).encode()
        stamp = round(t_s * 1e9)
        self._writer.add_message(self._channels[topic], log_time=stamp, data=data,
                                 publish_time=stamp, sequence=self._seq)
        self._seq += 1
        if t_s - self._last_flush_s >= self._flush_every_s:
            self._file.flush()
            self._last_flush_s = t_s

    def meta(self, record: dict[str, Any]) -> None:
        """Write the run's description (once, before the first tick)."""
        self._write("/drca/meta", 0.0, {"wall_time_unix_s": time.time(), **record})
        self._file.flush()

    def tick(self, t_s: float, record: dict[str, Any]) -> None:
        """Write one control tick: ``record`` holds TICK_FIELDS/TICK_LABELS arrays (N, ...)."""
        self._write("/drca/tick", t_s, {"t_s": t_s, **record})

    def event(self, t_s: float, kind: str, **fields: Any) -> None:
        """Write one event, e.g. ``event(t, "conflict_entered", vehicle=2)``."""
        self._write("/drca/event", t_s, {"t_s": t_s, "kind": kind, **fields})

    def close(self) -> None:
        """Write the summary and footer and close the file."""
        if self._closed:
            return
        self._closed = True
        self._writer.finish()
        self._file.close()

    def __enter__(self) -> FlightLogWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


@dataclass
class FlightLog:
    """A flight log read back into arrays. Time axis first: (T, N, ...)."""

    meta: dict[str, Any]
    t_s: np.ndarray
    fields: dict[str, np.ndarray]
    labels: dict[str, np.ndarray]
    events: list[dict[str, Any]] = field(default_factory=list)
    truncated: bool = False
    """True when the file ended without its footer (writer killed)."""

    @property
    def vehicle_ids(self) -> list[int]:
        return list(self.meta["vehicles"]["sys_id"])

    @property
    def d_sep_m(self) -> float:
        return float(self.meta["params"]["d_sep_m"])


def _iter_records(path: Path) -> Iterator[tuple[str, dict[str, Any]]]:
    """(topic, record) in file order; stops quietly at a truncated end (see FlightLog)."""
    channels: dict[int, str] = {}
    with open(path, "rb") as stream:
        reader = StreamReader(stream, skip_magic=False)
        try:
            for rec in reader.records:
                if isinstance(rec, Channel):
                    channels[rec.id] = rec.topic
                elif isinstance(rec, Message):
                    yield channels[rec.channel_id], json.loads(rec.data)
                elif isinstance(rec, Schema):
                    continue
        except (McapError, EOFError, ValueError, KeyError, struct.error) as exc:
            yield "__truncated__", {"error": str(exc)}


def read_log(path: str | Path) -> FlightLog:
    """Read a flight log, complete or cut short by a crash.

    Raises LogFormatError naming the file when it holds no meta record.
    """
    path = Path(path)
    meta: dict[str, Any] | None = None
    ticks: list[dict[str, Any]] = []
    events: list[dict[str, Any]] = []
    truncated = False
    for topic, rec in _iter_records(path):
        if topic == "/drca/meta":
            meta = rec
        elif topic == "/drca/tick":
            ticks.append(rec)
        elif topic == "/drca/event":
            events.append(rec)
        elif topic == "__truncated__":
            truncated = True
    if meta is None:
        raise LogFormatError(f"{path}: not a drca-gcs flight log (no /drca/meta record)")
    n_veh = len(meta["vehicles"]["sys_id"])
    t_s = np.array([r["t_s"] for r in ticks], dtype=float)
    fields: dict[str, np.ndarray] = {}
    for name, shape in TICK_FIELDS.items():
        fields[name] = _stack(ticks, name, (n_veh, *shape))
    labels = {name: np.array([r.get(name, [""] * n_veh) for r in ticks], dtype=object)
              .reshape(len(ticks), n_veh) for name in TICK_LABELS}
    return FlightLog(meta, t_s, fields, labels, events, truncated)


def _stack(ticks: list[dict[str, Any]], name: str, shape: tuple[int, ...]) -> np.ndarray:
    if not ticks:
        return np.zeros((0, *shape))
    rows = [r.get(name) for r in ticks]
    filled = [np.full(shape, np.nan) if row is None else
              np.array(row, dtype=float).reshape(shape) for row in rows]
    return np.stack(filled)
