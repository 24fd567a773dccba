"""Shards on Zenoh: this daemon's vehicle states out, the other shards' in (docs/sharding.md).

Wire format of ``drca/<fleet>/shard/<id>/states`` (little-endian, one message per tick):
a 16-byte header ``magic "DRSH", version u8 (2), reserved u8, count u16, stamp f64`` (the
sender's Unix time at publication), then ``count`` records of :data:`RECORD` (92 bytes each):
system id, flags (bit 0: the vehicle is flown on DRCA setpoints this tick, it does its half of
every pair; the other bits reserved, zero), position, velocity and the velocity its shard wants
it to fly (v_d, as of its last tick) [m, m/s; NED, fleet frame], separation [m] and the Unix
time the state was measured. (Version 1 had no v_d: every shard took a remote vehicle for one
flying as it wanted, never blocked.) A message of any other length, magic
or version is refused whole (:class:`WireError`); a record that fails the gate costs that
vehicle's sample only (gcs.core.remote_fleet).

:class:`ShardLink` owns the publisher and subscriber on a session it is given. Zenoh's callback
thread only keeps each shard's newest payload (latest wins, counted as superseded); the loop
decodes them at its tick (:meth:`ShardLink.exchange`).
"""

from __future__ import annotations

import asyncio
import contextlib
import struct
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import zenoh

from gcs.core.fleet_state import FleetSnapshot
from gcs.core.remote_fleet import Obstacles, RemoteFleet, nearest_m
from gcs.errors import GcsError
from gcs.settings import Settings, ShardSettings

MAGIC, VERSION = b"DRSH", 2
HEADER = struct.Struct("<4sBBHd")
#: RECORD flags bit: the vehicle is flown on DRCA setpoints (cooperates in avoidance).
FLAG_COOPERATING = 1
RECORD = np.dtype([("sys_id", "<u2"), ("flags", "<u2"), ("pos_ned_m", "<f8", (3,)),
                   ("vel_ned_m_s", "<f8", (3,)), ("vel_des_ned_m_s", "<f8", (3,)),
                   ("d_sep_m", "<f8"), ("t_unix_s", "<f8")])
#: Samples of the oldest remote state used per tick kept for the age percentiles.
AGE_WINDOW_TICKS = 30_000


class WireError(GcsError):
    """A states message that is not one (length, magic, version)."""


@dataclass(frozen=True, slots=True)
class States:
    """One decoded message: the sender's stamp and its records."""

    stamp_unix_s: float
    records: np.ndarray


def encode(sys_id: np.ndarray, pos_ned_m: np.ndarray, vel_ned_m_s: np.ndarray,
           vel_des_ned_m_s: np.ndarray, d_sep_m: np.ndarray, t_unix_s: np.ndarray,
           cooperating: np.ndarray, stamp_unix_s: float) -> bytes:
    rec = np.zeros(len(sys_id), RECORD)
    rec["flags"] = np.where(cooperating, FLAG_COOPERATING, 0)
    rec["sys_id"], rec["pos_ned_m"], rec["vel_ned_m_s"] = sys_id, pos_ned_m, vel_ned_m_s
    rec["vel_des_ned_m_s"] = vel_des_ned_m_s
    rec["d_sep_m"], rec["t_unix_s"] = d_sep_m, t_unix_s
    return HEADER.pack(MAGIC, VERSION, 0, len(rec), stamp_unix_s) + rec.tobytes()


def decode(payload: bytes) -> States:
    """Raises WireError naming what is wrong (the records' values are the gate's to judge)."""
    if len(payload) < HEADER.size:
        raise WireError(f"{len(payload)} bytes: shorter than the {HEADER.size}-byte header")
    magic, version, _, count, stamp = HEADER.unpack_from(payload)
    if magic != MAGIC or version != VERSION:
        raise WireError(f"not a drca shard states v{VERSION} message (magic {magic!r}, "
                        f"version {version})")
    want = HEADER.size + count * RECORD.itemsize
    if len(payload) != want:
        raise WireError(f"{len(payload)} bytes: {count} records need {want}")
    return States(stamp, np.frombuffer(payload, RECORD, count, HEADER.size))


def open_shard(stack: contextlib.ExitStack | contextlib.AsyncExitStack, settings: Settings,
               session: zenoh.Session) -> ShardLink | None:
    """The shard link of ``settings.shard`` on ``session`` (closed with ``stack``), or None
    when the daemon is not sharded. Under a scaled event loop (gcs.clock.ScaledTimeLoop:
    benchmarks in slow or fast motion) the shards' shared clock is the Unix time scaled by its
    speed-up, so that ages are in the simulation's seconds in every process."""
    if not settings.shard.enabled:
        return None
    speedup = float(getattr(asyncio.get_running_loop(), "speedup", 1.0))
    link = ShardLink(settings.shard, settings.shard.fleet or settings.zenoh.fleet, session,
                     unix_clock=time.time if speedup == 1.0 else lambda: time.time() * speedup)
    stack.callback(link.close)
    return link


def states_key(fleet: str, shard: str) -> str:
    return f"drca/{fleet}/shard/{shard}/states"


def shard_of(fleet: str, key: str) -> str | None:
    """``drca/<fleet>/shard/<id>/states`` -> id; anything else -> None."""
    parts = key.split("/")
    if len(parts) == 5 and parts[:3] == ["drca", fleet, "shard"] and parts[4] == "states":
        return parts[3]
    return None


class ShardLink:
    """This shard's side of the exchange; see the module docstring."""

    def __init__(self, settings: ShardSettings, fleet: str, session: zenoh.Session,
                 unix_clock: Callable[[], float] = time.time) -> None:
        assert settings.id is not None
        self.settings, self.fleet, self.now = settings, fleet, unix_clock
        self.remote = RemoteFleet(forget_s=settings.forget_s, own_shard=settings.id)
        self._lock = threading.Lock()
        self._inbox: dict[str, bytes] = {}
        self.counts = {"sent": 0, "received": 0, "superseded": 0, "refused_not_peer": 0,
                       "refused_malformed": 0, "send_errors": 0}
        self.last_error: str | None = None
        self.min_border_separation_m = float("inf")
        """Smallest believed distance between one of our airborne vehicles and an airborne
        remote one, over the run [m]."""
        self._oldest = np.full(AGE_WINDOW_TICKS, np.nan)
        self._next = 0
        self._pub = session.declare_publisher(
            states_key(fleet, settings.id), encoding=zenoh.Encoding.APPLICATION_OCTET_STREAM,
            congestion_control=zenoh.CongestionControl.DROP)
        self._sub = session.declare_subscriber(states_key(fleet, "*"), self._on_sample)

    def close(self) -> None:
        with contextlib.suppress(zenoh.ZError):   # the session is already closed
            self._sub.undeclare()
        with contextlib.suppress(zenoh.ZError):
            self._pub.undeclare()

    # ---- Zenoh's thread ------------------------------------------------------------------
    def _on_sample(self, sample: zenoh.Sample) -> None:
        shard = shard_of(self.fleet, str(sample.key_expr))
        if shard == self.settings.id:
            return                                   # our own publication
        payload = sample.payload.to_bytes()
        with self._lock:
            if shard is None or (self.settings.peers and shard not in self.settings.peers):
                self.counts["refused_not_peer"] += 1
                return
            self.counts["received"] += 1
            if shard in self._inbox:
                self.counts["superseded"] += 1
            self._inbox[shard] = payload

    # ---- the loop's tick -----------------------------------------------------------------
    def exchange(self, ids: list[int], snap: FleetSnapshot, cooperating: np.ndarray,
                 vel_des_ned_m_s: np.ndarray) -> Obstacles:
        """Publish our vehicles' states (the known ones; ``cooperating``: (N,) flown on DRCA
        setpoints; ``vel_des_ned_m_s``: (N, 3) the velocity each is to fly) and return the
        remote obstacles."""
        now = self.now()
        known = np.isfinite(snap.pos_ned_m).all(axis=1) & np.isfinite(snap.age_s)
        rows = np.flatnonzero(known)
        rows = rows[np.argsort(np.asarray(ids)[rows], kind="stable")]   # by id: the receiver's
        payload = encode(np.asarray(ids)[rows], snap.pos_ned_m[rows],    # table order
                         np.nan_to_num(snap.vel_ned_m_s[rows]),
                         np.nan_to_num(np.asarray(vel_des_ned_m_s)[rows]), snap.d_sep_m[rows],
                         now - snap.age_s[rows], np.asarray(cooperating, bool)[rows], now)
        try:
            self._pub.put(payload)
            self.counts["sent"] += 1
        except zenoh.ZError as exc:
            self.counts["send_errors"] += 1
            self.last_error = f"put: {exc}"
        with self._lock:
            inbox, self._inbox = self._inbox, {}
        for shard, data in inbox.items():
            try:
                states = decode(data)
            except WireError as exc:
                self.counts["refused_malformed"] += 1
                self.last_error = f"shard {shard}: {exc}"
                continue
            r = states.records
            self.remote.update(shard, r["sys_id"], r["pos_ned_m"], r["vel_ned_m_s"],
                               r["vel_des_ned_m_s"], r["d_sep_m"], r["t_unix_s"],
                               (r["flags"] & FLAG_COOPERATING) > 0, now)
        return self.remote.obstacles(now)

    def observe(self, pos_ned_m: np.ndarray, present: np.ndarray, obstacles: Obstacles,
                obstacle_present: np.ndarray) -> None:
        """After a tick: the border's believed separation and the oldest state of an airborne
        remote vehicle used (one on the ground is avoided by nobody: its age does not count)."""
        self.min_border_separation_m = min(
            self.min_border_separation_m, nearest_m(pos_ned_m, present, obstacles,
                                                    obstacle_present))
        if obstacle_present.any():
            self._oldest[self._next % AGE_WINDOW_TICKS] = float(
                obstacles.age_s[obstacle_present].max())
            self._next += 1

    def stats(self) -> dict[str, Any]:
        """For the status and the run summary (docs/sharding.md)."""
        ages = self._oldest[np.isfinite(self._oldest)]
        pct = {f"remote_age_{label}_ms": (round(float(np.percentile(ages, q)) * 1e3, 3)
                                          if ages.size else None)
               for q, label in ((50, "p50"), (99, "p99"))}
        border = self.min_border_separation_m
        return {"id": self.settings.id, "peers": list(self.settings.peers),
                "remote_shards": self.remote.shards, "remote_vehicles": len(self.remote),
                **self.counts, "remote_samples": self.remote.stats.samples,
                "rejected_samples": self.remote.stats.rejected_samples,
                "forgotten": self.remote.stats.forgotten, **pct,
                "min_border_separation_m": round(border, 4) if np.isfinite(border) else None,
                "last_error": self.last_error}
