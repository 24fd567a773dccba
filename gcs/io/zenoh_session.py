"""Zenoh plumbing shared by the daemon's publisher, the dashboard and ``watch`` (docs/telemetry.md).

* :func:`zenoh_config` turns :class:`ZenohSettings` into a ``zenoh.Config`` (JSON5 inserts).
* :func:`open_session` opens and closes a session off the event loop (opening a client session
  blocks until a router answers or ``connect_timeout_s`` passes).
* :class:`ThreadBridge` brings items from Zenoh's callback threads into asyncio in batches: the
  callback appends to a deque, and only the first item of a batch schedules a wake-up with
  ``call_soon_threadsafe``; the consumer drains everything queued by then.
* :class:`Keys` spells the key space ``drca/<fleet>/...`` in one place.
"""

from __future__ import annotations

import asyncio
import collections
import contextlib
import json
import logging
import threading
from collections.abc import AsyncIterator
from dataclasses import dataclass
from typing import Any, Generic, TypeVar

import zenoh

from gcs.errors import GcsError
from gcs.io.zenoh_auth import CMD_SEGMENT, apply_auth
from gcs.json_strict import dumps as strict_dumps
from gcs.settings import ZenohSettings

T = TypeVar("T")

log = logging.getLogger(__name__)

#: Bound of a bridge's queue: past it the oldest items are dropped (and counted).
BRIDGE_CAPACITY = 10_000
#: Zenoh's shared-memory transport, off: between two processes on one host it moves messages
#: above a few KB (a ``status`` reply) through a pool it maps at the first one, about 16 MB of
#: shared pages and 8 MB of heap in the service (bench/soak.py saw the 8 MB arrive after its
#: warm-up); every message here is JSON of at most tens of KB, which TCP carries as well.
SHARED_MEMORY = False


class TelemetryError(GcsError):
    """Zenoh could not be opened (bad endpoint, no router within the timeout)."""


@dataclass(frozen=True, slots=True)
class Keys:
    """The key space of one fleet (docs/telemetry.md)."""

    fleet: str

    @property
    def root(self) -> str:
        return f"drca/{self.fleet}"

    def state(self, sys_id: int | str) -> str:
        return f"{self.root}/vehicle/{sys_id}/state"

    def drca(self, sys_id: int | str) -> str:
        return f"{self.root}/vehicle/{sys_id}/drca"

    def vehicle_token(self, sys_id: int | str) -> str:
        return f"{self.root}/vehicle/{sys_id}"

    @property
    def events(self) -> str:
        return f"{self.root}/events"

    @property
    def status(self) -> str:
        return f"{self.root}/status"

    def run(self, run_id: str) -> str:
        """A service run's progress and summary, e.g. ``drca/<fleet>/run/a-1f2e3d`` (``*``:
        every run)."""
        return f"{self.root}/run/{run_id}"

    def command(self, name: str) -> str:
        """The service's command queryable, e.g. ``drca/<fleet>/cmd/hold``."""
        return f"{self.root}/{CMD_SEGMENT}/{name}"

    @property
    def daemon_token(self) -> str:
        return f"{self.root}/daemon"

    @property
    def all(self) -> str:
        return f"{self.root}/**"


def parse_key(keys: Keys, key: str) -> tuple[str, int | None]:
    """``drca/F/vehicle/3/state`` -> ("state", 3); ``drca/F/events`` -> ("events", None).

    Liveliness keys: ``drca/F/vehicle/3`` -> ("vehicle", 3), ``drca/F/daemon`` -> ("daemon",
    None). Anything else -> ("", None).
    """
    parts = key.removeprefix(keys.root + "/").split("/")
    if parts[0] == "vehicle" and len(parts) in (2, 3) and parts[1].isdigit():
        return (parts[2] if len(parts) == 3 else "vehicle"), int(parts[1])
    if len(parts) == 1 and parts[0] in ("events", "status", "daemon"):
        return parts[0], None
    return "", None


def zenoh_config(settings: ZenohSettings) -> zenoh.Config:
    """A session config: mode, endpoints, multicast scouting, client connect timeout, auth;
    shared memory off (:data:`SHARED_MEMORY`)."""
    config = zenoh.Config()
    try:
        config.insert_json5("mode", json.dumps(settings.mode))
        config.insert_json5("transport/shared_memory/enabled", json.dumps(SHARED_MEMORY))
        config.insert_json5("connect/endpoints", json.dumps(list(settings.connect)))
        listen = list(settings.listen) if settings.mode == "peer" else []   # clients never listen
        config.insert_json5("listen/endpoints", json.dumps(listen))
        config.insert_json5("scouting/multicast/enabled", json.dumps(settings.multicast_scouting))
        if settings.mode == "client":
            config.insert_json5("connect/timeout_ms",
                                json.dumps(int(settings.connect_timeout_s * 1e3)))
        apply_auth(config, settings.auth, settings.fleet)      # [zenoh.auth]: docs/service.md
    except zenoh.ZError as exc:
        raise TelemetryError(f"zenoh: bad configuration: {exc}") from exc
    return config


@contextlib.asynccontextmanager
async def open_session(settings: ZenohSettings) -> AsyncIterator[zenoh.Session]:
    """A Zenoh session, opened and closed in a worker thread (both may block)."""
    config = zenoh_config(settings)
    try:
        session = await asyncio.to_thread(zenoh.open, config)
    except zenoh.ZError as exc:
        if "Address already in use" in str(exc):
            raise TelemetryError(
                f"zenoh.listen: {', '.join(settings.listen)}: address already in use (another "
                f"daemon or sim? set [zenoh] listen, or sim --zenoh-listen, elsewhere)"
            ) from exc
        where = ", ".join(settings.connect) or "no endpoint"
        raise TelemetryError(f"zenoh: cannot open a {settings.mode} session ({where}): "
                             f"{str(exc).partition(' at /')[0]}") from exc
    log.info("zenoh: %s session open (listen %s, connect %s, auth %s)", settings.mode,
             list(settings.listen), list(settings.connect),
             "on" if settings.auth.enabled else "off",
             extra={"zenoh_mode": settings.mode, "fleet": settings.fleet})
    try:
        yield session
    finally:
        await asyncio.to_thread(session.close)


class ThreadBridge(Generic[T]):
    """Items from Zenoh's threads into asyncio, one wake-up per batch (not one per item).

    ``push`` may be called from any thread; ``batch()`` awaits and returns everything queued.
    A consumer that waits on several sources passes its own ``ready`` event and calls ``drain``.
    Bounded: past ``capacity`` the oldest items are dropped and counted in ``dropped``.
    """

    def __init__(self, loop: asyncio.AbstractEventLoop, capacity: int = BRIDGE_CAPACITY, *,
                 ready: asyncio.Event | None = None) -> None:
        self._loop = loop
        self._items: collections.deque[T] = collections.deque()
        self._capacity = capacity
        self._lock = threading.Lock()
        self._wake_pending = False
        self._ready = ready or asyncio.Event()
        """Set while items wait; may be shared with other wake-up sources of the consumer."""
        self.dropped = 0
        self.wakeups = 0
        """Wake-ups scheduled so far (one per batch; tests check batching with it)."""

    def push(self, item: T) -> None:
        """Queue ``item`` (any thread); wakes the loop only if no wake-up is pending."""
        with self._lock:
            if len(self._items) >= self._capacity:
                self._items.popleft()
                self.dropped += 1
            self._items.append(item)
            if self._wake_pending:
                return
            self._wake_pending = True
            self.wakeups += 1
        with contextlib.suppress(RuntimeError):      # loop closed while Zenoh still delivers
            self._loop.call_soon_threadsafe(self._ready.set)

    def drain(self) -> list[T]:
        """Everything queued now, oldest first (loop thread; never blocks)."""
        with self._lock:
            items = list(self._items)
            self._items.clear()
            self._wake_pending = False
            self._ready.clear()
        return items

    async def batch(self) -> list[T]:
        """Wait for at least one item; return the whole batch."""
        while True:
            await self._ready.wait()
            items = self.drain()
            if items:
                return items


def dumps(obj: Any) -> str:
    """Strict, compact JSON (NaN and inf become null; gcs.json_strict)."""
    return strict_dumps(obj).decode()


