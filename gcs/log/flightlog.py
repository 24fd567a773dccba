"""The flight log: MCAP with typed JSON channels that Foxglove opens natively, crash-safe.

Channels (docs/flight_log.md has every field; schemas in gcs/log/schemas.py):

* ``/drca/meta``               drca.Meta, once, first: mission, vehicles, parameters, start time.
* ``/drca/vehicle/ID``         drca.VehicleState, every tick, one per vehicle (plot these).
* ``/drca/vehicle/ID/scene``   foxglove.SceneUpdate at SCENE_HZ: the vehicle, its velocity arrow,
  its d_sep and gamma circles, coloured by DRCA mode (red maneuver, amber maintain, green free).
* ``/drca/fleet``              drca.Fleet, every tick: smallest separation of airborne vehicles.
* ``/drca/events``             foxglove.Log: events (conflict, separation, link, arm, ...) and
  the vehicles' STATUSTEXT, with ``kind``, ``t_s`` and the event's ``fields``.
* ``/tf``                      foxglove.FrameTransform world (x east, y north, z up) -> ned.

``log_time`` is Unix time in ns: that of loop time 0 (the first tick) plus the loop time, which
every record also carries as ``t_s``; the meta record's is when the file was opened. Chunked
(zstd) with a chunk index and a summary; the open chunk is closed and the file flushed every
``flush_every_s`` of loop time, so a ``kill -9`` loses at most that much.
A file without its footer reads back up to its last complete chunk (``truncated = True``).
"""

from __future__ import annotations

import json
import math
import re
import struct
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

import numpy as np
from mcap.exceptions import McapError
from mcap.records import Channel, Message
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType, Writer

from gcs.errors import LogFormatError
from gcs.json_strict import dumps
from gcs.log import schemas
from gcs.log.scene import fleet_record, scene_update, world_to_ned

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
FLAG_FIELDS = ("in_bound", "conflict", "collision", "present")
VECTOR_FIELDS = {k: s[0] for k, s in TICK_FIELDS.items() if s}
#: Per-vehicle string columns of a tick record.
TICK_LABELS = ("mode", "phase", "source")
SCENE_HZ = 10.0
#: The fleet's scenes are written in this many groups, one group per 1/(SCENE_HZ*SPREAD) s.
SCENE_SPREAD = 5
#: foxglove.Log levels of event kinds (others are INFO).
EVENT_LEVELS = {"separation_below_d_sep": 3, "link_lost": 3, "velocity_bias": 3,
                "velocity_monitor_alarm": 4,
                "start_failed": 4, "stopped_by_signal": 3}
_VEHICLE_TOPIC = re.compile(r"^/drca/vehicle/(\d+)$")


def _jsonable(value: Any) -> Any:
    """``value`` for gcs.json_strict.dumps: float arrays rounded to 6 decimals, anything JSON
    has no type for as its str, at any depth (NaN and inf are dumps's to write as null)."""
    if isinstance(value, np.ndarray):
        return value if value.dtype == bool else np.round(value.astype(float), 6)
    if isinstance(value, dict):
        return {k: _jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_jsonable(v) for v in value]
    if value is None or isinstance(value, str | int | float | np.generic):
        return value
    return str(value)


def _stamp(ns: int) -> dict[str, int]:
    return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}


class FlightLogWriter:
    """Append-only MCAP flight log. Use as a context manager; ``meta`` first, then ticks."""

    def __init__(self, path: str | Path, *, flush_every_s: float = 0.5,
                 start_unix_ns: int | None = None, anchor_unix_ns: int | None = None) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.start_unix_ns = time.time_ns() if start_unix_ns is None else int(start_unix_ns)
        self._anchor_ns = anchor_unix_ns if anchor_unix_ns is not None else (
            None if start_unix_ns is None else int(start_unix_ns))
        """Unix ns of loop time 0: given (``anchor_unix_ns``: a rotated log's next file keeps
        its predecessor's), ``start_unix_ns``, or taken at the first tick (the loop's clock
        starts after the links are up, well after the file is opened)."""
        self._file: IO[bytes] = open(self.path, "wb")
        self._writer = Writer(self._file, chunk_size=256 * 1024,
                              compression=CompressionType.ZSTD, use_statistics=True)
        self._writer.start(profile="", library="drca-gcs")
        self._channels: dict[str, int] = {}
        self._schema_ids: dict[str, int] = {}
        for topic, schema in (("/drca/meta", schemas.META), ("/drca/events", schemas.LOG),
                              ("/drca/fleet", schemas.FLEET), ("/tf", schemas.FRAME_TRANSFORM)):
            self._channel(topic, schema)
        self.ids: list[int] = []
        self._d_sep_m = self._gamma_m = math.nan
        self._seq = 0
        self._flush_every_s = flush_every_s
        self._last_flush_s = -math.inf
        self._last_scene = -1
        self._closed = False

    def _channel(self, topic: str, schema: dict[str, Any]) -> int:
        title = schema["title"]
        if title not in self._schema_ids:
            self._schema_ids[title] = self._writer.register_schema(
                title, "jsonschema", schemas.encode(schema))
        self._channels[topic] = self._writer.register_channel(topic, "json",
                                                              self._schema_ids[title])
        return self._channels[topic]

    @property
    def anchor_unix_ns(self) -> int | None:
        """Unix ns of loop time 0 (None before the first tick when not given)."""
        return self._anchor_ns

    def anchor_at(self, unix_ns: int) -> None:
        """Loop time 0 is Unix ``unix_ns`` (taken by the caller at its first tick)."""
        self._anchor_ns = int(unix_ns)

    def unix_ns(self, t_s: float) -> int:
        """log_time of loop time ``t_s`` [Unix ns]."""
        if self._anchor_ns is None:
            self._anchor_ns = time.time_ns() - round(t_s * 1e9)
        return self._anchor_ns + round(t_s * 1e9)

    def _put(self, topic: str, t_s: float, data: bytes, stamp: int | None = None) -> None:
        stamp = self.unix_ns(t_s) if stamp is None else stamp
        self._writer.add_message(self._channels[topic], log_time=stamp, data=data,
                                 publish_time=stamp, sequence=self._seq)
        self._seq += 1

    def _maybe_flush(self, t_s: float) -> None:
        if t_s - self._last_flush_s >= self._flush_every_s:
            self._put("/tf", t_s, dumps(world_to_ned(_stamp(self.unix_ns(t_s)))))
            self._writer.flush()          # closes the chunk, writes it out, flushes the file
            self._last_flush_s = t_s

    def meta(self, record: dict[str, Any]) -> None:
        """Write the run's description (once, before the first tick); registers the vehicles."""
        self.ids = [int(i) for i in record["vehicles"]["sys_id"]]
        params = record.get("params") or {}
        self._d_sep_m = float(params.get("d_sep_m", math.nan))
        self._gamma_m = float(params.get("gamma_m", math.nan))
        state = schemas.vehicle_state_schema(VECTOR_FIELDS, FLAG_FIELDS, TICK_LABELS)
        for sys_id in self.ids:
            self._channel(f"/drca/vehicle/{sys_id}", state)
            self._channel(f"/drca/vehicle/{sys_id}/scene", schemas.SCENE_UPDATE)
        full = {"wall_time_unix_s": self.start_unix_ns / 1e9,
                "start_unix_ns": self.start_unix_ns, **record}
        self._put("/drca/meta", 0.0, dumps(_jsonable(full)), stamp=self.start_unix_ns)
        self._writer.flush()

    def tick(self, t_s: float, record: dict[str, Any]) -> None:
        """Write one control tick: ``record`` holds TICK_FIELDS/TICK_LABELS arrays (N, ...)."""
        n = len(self.ids)
        cols: dict[str, list[Any]] = {}          # per field, one value per vehicle
        for name in TICK_FIELDS:
            value = record.get(name)
            if value is None:
                cols[name] = [None] * n
            elif name in FLAG_FIELDS:
                cols[name] = np.asarray(value, dtype=bool).tolist()
            else:                                 # NaN and inf are written as null
                cols[name] = np.round(np.asarray(value, dtype=float), 6).tolist()
        for name in TICK_LABELS:
            value = record.get(name)
            cols[name] = list(value) if value is not None else [None] * n
        vel = np.asarray(record.get("vel_ned_m_s", np.full((n, 3), np.nan)), dtype=float)
        cols["speed_ne_m_s"] = np.round(np.hypot(vel[:, 0], vel[:, 1]), 6).tolist()
        t_round = round(t_s, 6)
        names = ("sys_id", *cols)
        for row in zip(self.ids, *cols.values(), strict=True):
            self._put(f"/drca/vehicle/{row[0]}", t_s,
                      dumps({"t_s": t_round, **dict(zip(names, row, strict=True))}))
        present = np.asarray(record.get("present", np.zeros(n, bool)), dtype=bool)
        pos = np.asarray(record["pos_ned_m"], dtype=float)
        self._put("/drca/fleet", t_s, dumps(fleet_record(
            t_round, pos, present, np.asarray(record.get("conflict", np.zeros(n)), bool),
            self._d_sep_m)))
        # each vehicle's scene at SCENE_HZ, spread over the ticks (no burst of N at once)
        k = round(t_s * SCENE_HZ * SCENE_SPREAD)
        if k != self._last_scene:
            self._last_scene = k
            stamp = _stamp(self.unix_ns(t_s))
            for i in range(k % SCENE_SPREAD, n, SCENE_SPREAD):
                sys_id = self.ids[i]
                self._put(f"/drca/vehicle/{sys_id}/scene", t_s, dumps(scene_update(
                    stamp, sys_id, cols["pos_ned_m"][i], cols["vel_ned_m_s"][i],
                    cols["mode"][i], bool(present[i]), cols["conflict"][i],
                    self._d_sep_m, self._gamma_m)))
        self._maybe_flush(t_s)

    def event(self, t_s: float, kind: str, **fields: Any) -> None:
        """Write one event, e.g. ``event(t, "conflict_entered", vehicle=2)``."""
        data = _jsonable(fields)
        words = " ".join(f"{k}={dumps(v).decode()}" for k, v in data.items())
        self._log(t_s, EVENT_LEVELS.get(kind, 2), f"{kind} {words}".strip(), "drca-gcs",
                  kind, data)

    def statustext(self, t_s: float, vehicle: int, severity: int | None, text: str) -> None:
        """A vehicle's STATUSTEXT (MAV_SEVERITY 0 emergency .. 7 debug; None unknown)."""
        level = 2 if severity is None else 5 if severity <= 2 else 4 if severity == 3 else \
            3 if severity == 4 else 2 if severity <= 6 else 1
        self._log(t_s, level, text, f"vehicle {vehicle}", "statustext",
                  {"vehicle": vehicle, "severity": severity, "text": text})

    def _log(self, t_s: float, level: int, message: str, name: str, kind: str,
             fields: dict[str, Any]) -> None:
        stamp = _stamp(self.unix_ns(t_s))
        self._put("/drca/events", t_s, dumps({
            "timestamp": stamp, "level": level, "message": message, "name": name, "file": "",
            "line": 0, "t_s": round(t_s, 6), "kind": kind, "fields": fields}))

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
    try:
        stream = open(path, "rb")
    except OSError as exc:
        raise LogFormatError(f"{path}: cannot read: {exc.strerror}") from exc
    with stream:
        reader = StreamReader(stream, skip_magic=False)
        try:
            for rec in reader.records:
                if isinstance(rec, Channel):
                    channels[rec.id] = rec.topic
                elif isinstance(rec, Message):
                    topic = channels[rec.channel_id]
                    if topic.endswith("/scene") or topic in ("/tf", "/drca/fleet"):
                        continue            # derived views: nothing read_log needs
                    yield topic, json.loads(rec.data)
        except (McapError, EOFError, ValueError, KeyError, struct.error) as exc:
            yield "__truncated__", {"error": str(exc)}


def read_log(path: str | Path) -> FlightLog:
    """Read a flight log, complete or cut short by a crash (also the older one-channel format).

    Raises LogFormatError naming the file when it holds no meta record.
    """
    path = Path(path)
    meta: dict[str, Any] | None = None
    rows: dict[float, dict[int, dict[str, Any]]] = {}
    legacy: list[dict[str, Any]] = []
    events: list[dict[str, Any]] = []
    truncated = False
    for topic, rec in _iter_records(path):
        if topic == "/drca/meta":
            meta = rec
        elif _VEHICLE_TOPIC.match(topic):
            rows.setdefault(rec["t_s"], {})[rec["sys_id"]] = rec
        elif topic == "/drca/events":
            events.append({"t_s": rec["t_s"], "kind": rec["kind"], **rec.get("fields", {})})
        elif topic == "/drca/tick":
            legacy.append(rec)
        elif topic == "/drca/event":
            events.append(rec)
        elif topic == "__truncated__":
            truncated = True
    if meta is None:
        raise LogFormatError(f"{path}: not a drca-gcs flight log (no /drca/meta record)")
    ids = list(meta["vehicles"]["sys_id"])
    ticks = legacy or [_fleet_row(by_id, ids) for by_id in rows.values() if len(by_id) == len(ids)]
    n_veh = len(ids)
    t_s = np.array([r["t_s"] for r in ticks], dtype=float)
    fields = {name: _stack(ticks, name, (n_veh, *shape)) for name, shape in TICK_FIELDS.items()}
    labels = {name: np.array([[x if x is not None else "" for x in r.get(name) or [""] * n_veh]
                              for r in ticks], dtype=object).reshape(len(ticks), n_veh)
              for name in TICK_LABELS}
    return FlightLog(meta, t_s, fields, labels, events, truncated)


def _fleet_row(by_id: dict[int, dict[str, Any]], ids: list[int]) -> dict[str, Any]:
    """Per-vehicle rows of one tick -> the fleet record (lists in declaration order)."""
    recs = [by_id[i] for i in ids]
    row: dict[str, Any] = {"t_s": recs[0]["t_s"]}
    for name in (*TICK_FIELDS, *TICK_LABELS):
        row[name] = [r.get(name) for r in recs]
    return row


def _stack(ticks: list[dict[str, Any]], name: str, shape: tuple[int, ...]) -> np.ndarray:
    if not ticks:
        return np.zeros((0, *shape))
    filled = []
    for r in ticks:
        row = r.get(name)
        if row is None:
            filled.append(np.full(shape, np.nan))
            continue
        if len(shape) > 1:
            row = [[math.nan] * shape[1] if v is None else v for v in row]
        filled.append(np.array(row, dtype=float).reshape(shape))
    return np.stack(filled)
