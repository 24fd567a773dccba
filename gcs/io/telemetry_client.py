"""The listening side of docs/telemetry.md: what the dashboard and ``watch`` know about a fleet.

:class:`FleetView` is pure: it folds decoded samples (state, drca, events, liveliness, status
replies) into the latest picture of the fleet. :class:`TelemetryClient` owns a Zenoh session,
subscribes to ``drca/<fleet>/**`` and its liveliness tokens, and feeds a FleetView from
Zenoh's threads in batches (:class:`ThreadBridge`); it also asks ``status`` now and then (the
reply carries the mission's waypoints and the parameters).
"""

from __future__ import annotations

import asyncio
import collections
import contextlib
import json
import logging
import math
import time
from collections.abc import AsyncIterator, Callable
from dataclasses import dataclass, field
from typing import Any

import zenoh

from gcs.io.zenoh_session import Keys, ThreadBridge, dumps, open_session, parse_key
from gcs.settings import ZenohSettings

log = logging.getLogger(__name__)

#: Events a view keeps (oldest dropped first).
EVENT_HISTORY = 200
#: A vehicle whose last sample is older than this is shown as stale [s] (state comes at 20 Hz).
STALE_AFTER_S = 1.0
#: Trail of the flown path: a point per TRAIL_STEP_M moved, the last TRAIL_POINTS kept [m].
TRAIL_STEP_M, TRAIL_POINTS = 0.05, 4000
#: How often the client asks ``status`` [s], and how long it waits for replies [s].
STATUS_PERIOD_S, STATUS_TIMEOUT_S = 2.0, 2.0

#: Operator commands the dashboard sends (the service's queryables, docs/telemetry.md), and how
#: long it waits for the reply [s].
COMMANDS = ("hold", "land")
COMMAND_TIMEOUT_S = 3.0

#: One decoded item: (kind, key, payload). kind is "put", "delete", "alive", "gone" or "status".
Item = tuple[str, str, Any]


@dataclass
class VehicleView:
    """The latest of one vehicle; ``rx_s`` is when its last sample arrived [s; monotonic]."""

    id: int
    state: dict[str, Any] | None = None
    drca: dict[str, Any] | None = None
    alive: bool = False
    """Its liveliness token (``drca/<fleet>/vehicle/<id>``) is present: link up."""
    rx_s: float = float("nan")
    trail_ne_m: collections.deque[tuple[float, float]] = field(
        default_factory=lambda: collections.deque(maxlen=TRAIL_POINTS))
    """The flown path as received, (north, east) [m; NED], a point per TRAIL_STEP_M."""

    def rx_age_s(self, now_s: float) -> float | None:
        """Time since its last sample arrived [s]; None: nothing yet."""
        return now_s - self.rx_s if math.isfinite(self.rx_s) else None

    def stale(self, now_s: float) -> bool:
        """No sample for STALE_AFTER_S (or none ever): what is shown is old."""
        age = self.rx_age_s(now_s)
        return age is None or age > STALE_AFTER_S

    def _extend_trail(self, pos_ned_m: Any) -> None:
        if not pos_ned_m or pos_ned_m[0] is None or pos_ned_m[1] is None:
            return
        n, e = float(pos_ned_m[0]), float(pos_ned_m[1])
        if self.trail_ne_m:
            n0, e0 = self.trail_ne_m[-1]
            if math.hypot(n - n0, e - e0) < TRAIL_STEP_M:
                return
        self.trail_ne_m.append((n, e))


@dataclass
class FleetView:
    """Everything known about one fleet, from telemetry only."""

    fleet: str
    vehicles: dict[int, VehicleView] = field(default_factory=dict)
    events: collections.deque[dict[str, Any]] = field(
        default_factory=lambda: collections.deque(maxlen=EVENT_HISTORY))
    daemon_alive: bool = False
    """The daemon's liveliness token is present (it goes when its session does, even kill -9)."""
    daemon_seen: bool = False
    """The daemon's token was present at some time: not alive now means it went away."""
    rx_s: float = float("nan")
    """When the last sample of any kind arrived [s; monotonic]."""
    status: dict[str, Any] | None = None
    samples: int = 0
    """Samples folded in so far."""
    event_count: int = 0
    """Events received so far (``events`` keeps the last EVENT_HISTORY)."""

    def vehicle(self, sys_id: int) -> VehicleView:
        if sys_id not in self.vehicles:
            self.vehicles[sys_id] = VehicleView(sys_id)
        return self.vehicles[sys_id]

    def apply(self, item: Item, now_s: float) -> None:
        """Fold one decoded item in (see :data:`Item`)."""
        kind, key, payload = item
        what, sys_id = parse_key(Keys(self.fleet), key)
        self.samples += 1
        if kind in ("put", "status"):
            self.rx_s = now_s
        if kind == "status":
            self.status = payload
            for view in payload.get("vehicles", []):
                vehicle = self.vehicle(int(view["id"]))
                vehicle.state = vehicle.state or {"id": view["id"], **view["state"]}
                vehicle.drca = vehicle.drca or {"id": view["id"], **view["drca"]}
        elif kind in ("alive", "gone"):
            if what == "daemon":
                self.daemon_alive = kind == "alive"
                self.daemon_seen |= self.daemon_alive
            elif what == "vehicle" and sys_id is not None:
                self.vehicle(sys_id).alive = kind == "alive"
        elif kind == "put" and what in ("state", "drca") and sys_id is not None:
            vehicle = self.vehicle(sys_id)
            setattr(vehicle, what, payload)
            vehicle.rx_s = now_s
            if what == "state" and isinstance(payload, dict):
                vehicle._extend_trail(payload.get("pos_ned_m"))
        elif kind == "put" and what == "events":
            self.events.append(payload)
            self.event_count += 1

    def events_after(self, count: int) -> list[dict[str, Any]]:
        """The events received after the first ``count`` (as many as are still kept)."""
        new = min(self.event_count - count, len(self.events))
        return list(self.events)[len(self.events) - new:] if new > 0 else []

    def pair_margins_m(self) -> dict[str, float]:
        """Horizontal separation minus d_sep of every airborne-looking pair [m], "i-j" -> m."""
        d_sep = ((self.status or {}).get("params") or {}).get("d_sep_m", 1.0)
        pos = {i: v.state["pos_ned_m"] for i, v in sorted(self.vehicles.items())
               if v.state and v.state.get("pos_ned_m") and None not in v.state["pos_ned_m"]}
        ids = list(pos)
        out = {}
        for a, i in enumerate(ids):
            for j in ids[a + 1:]:
                dn, de = pos[j][0] - pos[i][0], pos[j][1] - pos[i][1]
                out[f"{i}-{j}"] = (dn * dn + de * de) ** 0.5 - d_sep
        return out


def decode_sample(sample: zenoh.Sample, *, liveliness: bool = False) -> Item:
    """A Zenoh sample (on Zenoh's thread) -> an :data:`Item`; payloads are parsed JSON."""
    key = str(sample.key_expr)
    put = sample.kind == zenoh.SampleKind.PUT
    if liveliness:
        return ("alive" if put else "gone", key, None)
    if not put:
        return ("delete", key, None)
    try:
        return ("put", key, json.loads(sample.payload.to_bytes()))
    except ValueError:
        return ("bad", key, None)


class TelemetryClient:
    """Subscribes to one fleet; ``view`` is kept up to date while :meth:`run` runs."""

    def __init__(self, settings: ZenohSettings, *,
                 on_batch: Callable[[list[Item]], None] | None = None,
                 now_s: Callable[[], float] = time.monotonic) -> None:
        self.settings, self.keys = settings, Keys(settings.fleet)
        self.view = FleetView(settings.fleet)
        self._on_batch, self._now_s = on_batch, now_s
        self._stack = contextlib.AsyncExitStack()
        self._bridge: ThreadBridge[Item] | None = None
        self._session: zenoh.Session | None = None
        self.updated = asyncio.Event()
        """Set after each batch is folded in (a consumer clears it)."""

    async def __aenter__(self) -> TelemetryClient:
        self._bridge = ThreadBridge(asyncio.get_running_loop())
        bridge = self._bridge
        try:
            self._session = await self._stack.enter_async_context(open_session(self.settings))
            self._session.declare_subscriber(
                self.keys.all, lambda s: bridge.push(decode_sample(s)))
            self._session.liveliness().declare_subscriber(
                self.keys.all, lambda s: bridge.push(decode_sample(s, liveliness=True)),
                history=True)
        except BaseException:
            await self._stack.aclose()
            raise
        return self

    async def __aexit__(self, *exc: object) -> None:
        await self._stack.aclose()

    def request_status(self) -> None:
        """Ask ``status``; replies arrive in the same batches as samples (never blocks)."""
        assert self._session is not None and self._bridge is not None
        bridge = self._bridge

        def on_reply(reply: zenoh.Reply) -> None:
            if reply.ok is not None:
                with contextlib.suppress(ValueError):
                    bridge.push(("status", str(reply.ok.key_expr),
                                 json.loads(reply.ok.payload.to_bytes())))

        self._session.get(self.keys.status, on_reply, timeout=STATUS_TIMEOUT_S)

    async def command(self, name: str, vehicles: list[int],
                      timeout_s: float = COMMAND_TIMEOUT_S) -> tuple[bool, dict[str, Any]]:
        """Ask the service to ``name`` (hold, land) ``vehicles`` (empty: all): see
        :func:`send_command`."""
        assert self._session is not None
        return await asyncio.to_thread(send_command, self._session, self.keys, name, vehicles,
                                       timeout_s)

    async def run(self) -> None:
        """Fold batches into ``view`` until cancelled; ask ``status`` every few seconds and
        whenever a daemon appears."""
        assert self._bridge is not None
        next_status = 0.0
        while True:
            if self._now_s() >= next_status:
                self.request_status()
                next_status = self._now_s() + STATUS_PERIOD_S
            with contextlib.suppress(TimeoutError):
                async with asyncio.timeout(max(0.0, next_status - self._now_s())):
                    batch = await self._bridge.batch()
                    self._fold(batch)
                    if any(k == "alive" and parse_key(self.keys, key)[0] == "daemon"
                           for k, key, _ in batch):
                        next_status = 0.0

    def _fold(self, batch: list[Item]) -> None:
        now = self._now_s()
        for item in batch:
            self.view.apply(item, now)
        if self._on_batch is not None:
            self._on_batch(batch)
        self.updated.set()


def query_json(session: zenoh.Session, key: str, body: dict[str, Any] | None,
               timeout_s: float) -> tuple[bool, dict[str, Any]]:
    """Query ``key`` with ``body`` as JSON (blocking: run it in a thread). Returns (replied,
    the first reply); a command reply must be an object with a bool ``ok``: a Zenoh error
    reply or a malformed one is ``ok: false`` with an ``error`` saying which, and so is no
    reply within ``timeout_s`` (then ``replied`` is False)."""
    payload = None if body is None else dumps(body)
    for reply in session.get(key, payload=payload, encoding=zenoh.Encoding.APPLICATION_JSON,
                             timeout=timeout_s):
        if reply.ok is None:
            why = "no reply" if reply.err is None else reply.err.payload.to_string()
            return True, {"ok": False, "error": f"{key}: {why}"}
        try:
            answer = json.loads(reply.ok.payload.to_bytes())
        except ValueError:
            answer = None
        if not isinstance(answer, dict) or (body is not None
                                            and not isinstance(answer.get("ok"), bool)):
            return True, {"ok": False, "error": f"{key}: malformed reply (expected "
                                                f'{{"ok": bool, "error": str|null}})'}
        return True, answer
    return False, {"ok": False, "error": f"{key}: no reply within {timeout_s:g} s "
                                         f"(is the service, drca-gcs serve, running?)"}


def send_command(session: zenoh.Session, keys: Keys, name: str, vehicles: list[int],
                 timeout_s: float) -> tuple[bool, dict[str, Any]]:
    """The dashboard's ``hold`` / ``land`` of ``vehicles`` (empty list: all): (replied,
    ``{"ok": bool, "error": str | None}``), see :func:`query_json`."""
    if name not in COMMANDS:
        raise ValueError(f"command: must be one of {', '.join(COMMANDS)}, got {name!r}")
    replied, answer = query_json(session, keys.command(name), {"vehicles": vehicles}, timeout_s)
    error = answer.get("error")
    return replied, {"ok": answer["ok"], "error": None if error is None else str(error)}


@contextlib.asynccontextmanager
async def running_client(settings: ZenohSettings, **kw: Any) -> AsyncIterator[TelemetryClient]:
    """A :class:`TelemetryClient` with its :meth:`~TelemetryClient.run` task, for one block."""
    async with TelemetryClient(settings, **kw) as client, asyncio.TaskGroup() as group:
        task = group.create_task(client.run())
        try:
            yield client
        finally:
            task.cancel()
