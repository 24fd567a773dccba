"""Telemetry on Zenoh: the daemon's fleet, rate-limited, JSON (key space: docs/telemetry.md).

:class:`TelemetryPublisher` is an async context manager that owns one Zenoh session: it declares
one publisher per vehicle and key, the ``status`` queryable and the daemon's liveliness token.
Its :meth:`~TelemetryPublisher.run` task (in the daemon's TaskGroup) publishes

* ``vehicle/<id>/state`` at ``rate_hz`` and ``vehicle/<id>/drca`` at ``drca_rate_hz``, from the
  control loop's last tick (latest value wins: a late cycle is skipped, never queued);
* ``events`` as they happen: the loop's event sink only appends to a deque and sets an event,
  so the 50 Hz tick never waits for the network;
* the ``vehicle/<id>`` liveliness token of each vehicle while its MAVLink link is up;
* replies to ``status`` queries. The queryable's callback runs on a Zenoh thread: queries cross
  into the loop through a :class:`ThreadBridge` (one wake-up per batch) and are answered there,
  from the same consistent state the publishers use.

Every put uses congestion control DROP: a slow network loses samples rather than block the loop.
"""

from __future__ import annotations

import asyncio
import collections
import contextlib
import logging
import os
import time
from collections.abc import Callable
from typing import Any, Protocol

import zenoh

from gcs.io.zenoh_session import Keys, ThreadBridge, dumps, open_session
from gcs.mission.model import Goto, Mission
from gcs.settings import ZenohSettings

log = logging.getLogger(__name__)

#: Events kept for publishing when the network falls behind (oldest dropped first).
EVENT_BACKLOG = 1000
#: Vehicles published per slice: between slices the publisher yields to the event loop, so a
#: large fleet's cycle never holds up a control tick for long.
CHUNK_VEHICLES = 20
#: Timings kept for the bench and the tests (the most recent ones).
TIMING_HISTORY = 10_000


class TelemetrySource(Protocol):
    """What the publisher reads: :class:`gcs.daemon.ControlLoop` (or a bench's fake)."""

    event_sinks: list[Callable[[float, str, dict[str, object]], None]]

    def vehicle_views(self) -> list[dict[str, Any]]: ...


def loop_status(loop: Any) -> dict[str, Any]:
    """Run state, metrics, loop statistics and parameters of a ControlLoop, JSON-ready."""
    state, metrics, params = loop.state, loop.metrics, loop.params
    fence = params.geofence
    return {
        "t_s": state.t_s,
        "run": {"started": state.started, "done": state.done.is_set(),
                "completed": state.completed, "failure": state.failure,
                "lost": sorted(state.lost), "alarms": sorted(state.alarms)},
        "metrics": {"collisions": metrics.collisions,
                    "min_separation_m": metrics.min_separation_m,
                    "min_margin_m": metrics.min_margin_m,
                    "conflict_reentries": metrics.conflict_reentries,
                    "max_speed_m_s": loop.max_speed_m_s},
        "stats": {"ticks": loop.stats.ticks, "overruns": loop.stats.overruns,
                  "max_tick_ms": loop.stats.max_tick_s * 1e3},
        "params": {"d_sep_m": params.d_sep_m, "gamma_m": params.gamma_m,
                   "s_max_m_s": params.s_max_m_s, "rate_hz": params.rate_hz},
        "geofence": None if fence is None else {
            "north_min_m": fence.north_min_m, "north_max_m": fence.north_max_m,
            "east_min_m": fence.east_min_m, "east_max_m": fence.east_max_m},
        "command_path": loop.settings.command_path,
        **({"shard": loop.shard.stats()} if getattr(loop, "shard", None) is not None else {}),
    }


def mission_summary(mission: Mission | None) -> dict[str, Any] | None:
    """Name and, per vehicle, start and ``goto`` waypoints (north, east) [m; NED]."""
    if mission is None:
        return None
    return {"name": mission.name, "vehicles": [
        {"id": v.sys_id, "drca": v.drca, "start_ne_m": list(v.start_ne_m),
         "waypoints_ne_m": [[c.north_m, c.east_m] for c in mission.commands_for(v.sys_id)
                            if isinstance(c, Goto)]}
        for v in mission.vehicles]}


class _Cadence:
    """A rate cap on a monotonic clock: due() at most once per period, late cycles skipped."""

    def __init__(self, rate_hz: float, now_s: float) -> None:
        self.period_s = 1.0 / rate_hz
        self.next_s = now_s

    def due(self, now_s: float) -> bool:
        if now_s < self.next_s:
            return False
        self.next_s += self.period_s
        if self.next_s <= now_s:                  # fell behind: skip, do not catch up
            self.next_s = now_s + self.period_s
        return True


class TelemetryPublisher:
    """Publishes ``source`` on Zenoh under ``drca/<fleet>/``; see the module docstring."""

    def __init__(self, settings: ZenohSettings, source: TelemetrySource,
                 mission: Mission | None = None, *,
                 status_extra: Callable[[], dict[str, Any]] = dict,
                 now_s: Callable[[], float] = time.monotonic) -> None:
        self.settings, self.source, self.keys = settings, source, Keys(settings.fleet)
        self._status_extra, self._now_s = status_extra, now_s
        self._mission = mission_summary(mission)
        self._events: collections.deque[dict[str, Any]] = collections.deque(maxlen=EVENT_BACKLOG)
        self._seq = 0
        self._wake = asyncio.Event()
        self._queries: ThreadBridge[zenoh.Query] | None = None
        self._stack = contextlib.AsyncExitStack()
        self._session: zenoh.Session | None = None
        self._pubs: dict[str, zenoh.Publisher] = {}
        self._tokens: dict[int, zenoh.LivelinessToken] = {}
        """Liveliness tokens: 0 is the daemon's, others are vehicles' (ids are 1..254)."""
        self.published = 0
        """Samples put so far (state, drca and events)."""
        self.cycle_s: collections.deque[float] = collections.deque(maxlen=TIMING_HISTORY)
        """Duration of each recent publishing cycle, first to last put [s]."""
        self.hold_s: collections.deque[float] = collections.deque(maxlen=TIMING_HISTORY)
        """How long each recent slice of work held the event loop [s] (a cycle yields to the
        loop every CHUNK_VEHICLES vehicles)."""

    async def __aenter__(self) -> TelemetryPublisher:
        loop = asyncio.get_running_loop()
        self._queries = ThreadBridge(loop, ready=self._wake)
        try:
            self._session = await self._stack.enter_async_context(open_session(self.settings))
            session = self._session
            session.declare_queryable(self.keys.status, self._queries.push)
            self._stack.callback(self._undeclare_tokens)
            self._tokens[0] = session.liveliness().declare_token(self.keys.daemon_token)
        except BaseException:
            await self._stack.aclose()
            raise
        self.source.event_sinks.append(self.on_event)
        return self

    async def __aexit__(self, *exc: object) -> None:
        with contextlib.suppress(ValueError):
            self.source.event_sinks.remove(self.on_event)
        self._pubs.clear()
        await self._stack.aclose()

    @property
    def session(self) -> zenoh.Session:
        """The open session (``serve`` declares its command queryables on it)."""
        assert self._session is not None, "not entered"
        return self._session

    def _publisher(self, key: str) -> zenoh.Publisher:
        assert self._session is not None
        return self._session.declare_publisher(
            key, encoding=zenoh.Encoding.APPLICATION_JSON,
            congestion_control=zenoh.CongestionControl.DROP)

    def _undeclare_tokens(self) -> None:
        for token in self._tokens.values():
            token.undeclare()
        self._tokens.clear()

    # ---- the loop side -------------------------------------------------------------------
    def on_event(self, t_s: float, kind: str, fields: dict[str, object]) -> None:
        """Event sink of the control loop: queue and wake the publisher; never blocks."""
        self._seq += 1
        self._events.append({"seq": self._seq, "t_s": t_s, "kind": kind,
                             "wall_time_unix_s": time.time(), **fields})
        self._wake.set()

    async def run(self) -> None:
        """Publish until cancelled: views at their rates, events and queries as they come.

        A bug in here must not take the flight down with it (the TaskGroup would cancel the
        control loop): an unexpected error is logged once and telemetry stops.
        """
        try:
            await self._run()
        except Exception:
            log.exception("telemetry stopped: the flight goes on without it")

    async def _run(self) -> None:
        state = _Cadence(self.settings.rate_hz, self._now_s())
        drca = _Cadence(self.settings.drca_rate_hz or self.settings.rate_hz, self._now_s())
        while True:
            wait_s = min(state.next_s, drca.next_s) - self._now_s()
            if wait_s > 0 and not self._wake.is_set():
                with contextlib.suppress(TimeoutError):
                    async with asyncio.timeout(wait_s):
                        await self._wake.wait()
            self._wake.clear()
            start = cycle_start = time.perf_counter()
            now = self._now_s()
            send_state, send_drca = state.due(now), drca.due(now)
            self.publish_events()
            self.answer_queries()
            if send_state or send_drca:
                views = self.source.vehicle_views()
                for k in range(0, len(views), CHUNK_VEHICLES):
                    if k:                         # let a due control tick run in between
                        self.hold_s.append(time.perf_counter() - start)
                        await asyncio.sleep(0)
                        start = time.perf_counter()
                    self.publish_views(views[k:k + CHUNK_VEHICLES], state=send_state,
                                       drca=send_drca)
                self.cycle_s.append(time.perf_counter() - cycle_start)
            self.hold_s.append(time.perf_counter() - start)

    # ---- one cycle (public for the bench) ------------------------------------------------
    def publish_views(self, views: list[dict[str, Any]], *, state: bool = True,
                      drca: bool = True) -> None:
        """Put every vehicle's state and/or drca sample; update its liveliness token."""
        wall = time.time()
        for view in views:
            sys_id = view["id"]
            if state:
                self._put(self.keys.state(sys_id),
                          {"id": sys_id, "wall_time_unix_s": wall, **view["state"]})
            if drca:
                self._put(self.keys.drca(sys_id),
                          {"id": sys_id, "wall_time_unix_s": wall, **view["drca"]})
            self._vehicle_token(sys_id, view["state"].get("link") == "up")

    def publish_events(self) -> None:
        while self._events:
            self._put(self.keys.events, self._events.popleft())

    def answer_queries(self) -> None:
        assert self._queries is not None
        queries = self._queries.drain()
        if not queries:
            return
        payload = dumps(self.status())
        for query in queries:
            with query:
                try:
                    query.reply(self.keys.status, payload,
                                encoding=zenoh.Encoding.APPLICATION_JSON)
                except zenoh.ZError as exc:        # the querier went away: nothing to do
                    log.debug("status reply failed: %s", exc)

    def status(self) -> dict[str, Any]:
        """The ``status`` reply: fleet, daemon, run state, mission and every vehicle's view."""
        assert self._session is not None
        return {"fleet": self.settings.fleet, "wall_time_unix_s": time.time(),
                "daemon": {"pid": os.getpid(), "zid": str(self._session.zid()),
                           "rate_hz": self.settings.rate_hz,
                           "drca_rate_hz": self.settings.drca_rate_hz or self.settings.rate_hz},
                **self._status_extra(), "mission": self._mission,
                "vehicles": self.source.vehicle_views()}

    def _put(self, key: str, message: dict[str, Any]) -> None:
        pub = self._pubs.get(key)
        if pub is None:
            pub = self._pubs[key] = self._publisher(key)
        try:
            pub.put(dumps(message))
            self.published += 1
        except zenoh.ZError as exc:
            log.warning("zenoh: put on %s failed: %s", key, exc)

    def _vehicle_token(self, sys_id: int, up: bool) -> None:
        assert self._session is not None
        if up and sys_id not in self._tokens:
            self._tokens[sys_id] = self._session.liveliness().declare_token(
                self.keys.vehicle_token(sys_id))
        elif not up and sys_id in self._tokens:
            self._tokens.pop(sys_id).undeclare()



def daemon_telemetry(settings: ZenohSettings, loop: Any, mission: Mission) -> TelemetryPublisher:
    """The publisher of a :class:`gcs.daemon.ControlLoop` (status: :func:`loop_status`)."""
    return TelemetryPublisher(settings, loop, mission, status_extra=lambda: loop_status(loop))
