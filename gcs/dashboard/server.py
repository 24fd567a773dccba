"""The live web dashboard: Zenoh in, one static page and a Server-Sent Events stream out.

It reads only from Zenoh (:class:`gcs.io.telemetry_client.TelemetryClient`), so it shows any
daemon of the fleet on the network. A small asyncio HTTP/1.1 server (stdlib only) serves

* ``GET /``                    the page (``static/index.html``; no build step, no CDN);
* ``GET /static/NAME``         its script and style sheet;
* ``GET /events``              SSE: one ``frame`` (JSON) per push period, latest value wins;
* ``GET /api/frame``           the current frame as JSON (for scripts and curl);
* ``POST /api/cmd/hold``, ``POST /api/cmd/land``  body ``{"vehicles": [ids]}`` (empty: all):
  a Zenoh query to the service's ``drca/<fleet>/cmd/<name>`` queryable; the response is its
  reply ``{"ok": bool, "error": str|null}`` (200), or ``ok: false`` with 400 for a bad request
  and 503 when no service replied. Only ``Content-Type: application/json`` from the page's own
  origin is accepted, so another web site cannot make a browser send commands (CSRF).

A frame holds every vehicle's latest state and drca samples, link liveliness, receive ages and
staleness, the daemon's liveliness (and whether it was ever seen: gone means offline), the last
status reply (mission waypoints, d_sep, gamma, geofence) and the events newer than the client's
last. The first frame of each SSE stream also carries every vehicle's trail (the path flown so
far); later frames carry positions only, and the page extends the trails itself. Each SSE
client has a bounded queue; a slow browser skips frames.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
import math
import time
from importlib import resources
from typing import Any

from gcs.io.telemetry_client import COMMANDS, FleetView, TelemetryClient
from gcs.io.zenoh_session import dumps
from gcs.settings import ZenohSettings

log = logging.getLogger(__name__)

STATIC = {"index.html": "text/html; charset=utf-8",
          "dashboard.js": "text/javascript; charset=utf-8",
          "dashboard.css": "text/css; charset=utf-8"}
#: Frames a client may fall behind by before frames are skipped for it.
CLIENT_QUEUE = 4
MAX_REQUEST_BYTES = 8192
MAX_BODY_BYTES = 4096
REASONS = {200: "OK", 400: "Bad Request", 403: "Forbidden", 404: "Not Found",
           405: "Method Not Allowed", 415: "Unsupported Media Type", 503: "Service Unavailable"}


def frame(view: FleetView, now_s: float, events_since: int = 0, *,
          trails: bool = False) -> dict[str, Any]:
    """The JSON frame of ``view``, with the events after the first ``events_since`` (and every
    vehicle's ``trail_ne_m`` if ``trails``)."""
    status = None if view.status is None else \
        {k: v for k, v in view.status.items() if k != "vehicles"}
    vehicles: dict[str, dict[str, Any]] = {}
    for sys_id, v in sorted(view.vehicles.items()):
        vehicles[str(sys_id)] = {"id": sys_id, "alive": v.alive, "rx_age_s": v.rx_age_s(now_s),
                                 "stale": v.stale(now_s), "state": v.state, "drca": v.drca}
        if trails:
            vehicles[str(sys_id)]["trail_ne_m"] = [list(p) for p in v.trail_ne_m]
    last_rx = now_s - view.rx_s if math.isfinite(view.rx_s) else None
    return {"type": "frame", "fleet": view.fleet, "wall_time_unix_s": time.time(),
            "daemon_alive": view.daemon_alive, "daemon_seen": view.daemon_seen,
            "rx_age_s": last_rx, "vehicles": vehicles,
            "margins_m": view.pair_margins_m(), "status": status,
            "events": view.events_after(events_since), "event_count": view.event_count}


class Dashboard:
    """The dashboard process's core: a TelemetryClient and the HTTP/SSE server."""

    def __init__(self, zenoh: ZenohSettings, *, host: str = "127.0.0.1", port: int = 8080,
                 push_hz: float = 10.0) -> None:
        self.zenoh, self.host, self.port, self.push_s = zenoh, host, port, 1.0 / push_hz
        self.client: TelemetryClient | None = None
        self._clients: set[asyncio.Queue[str | None]] = set()
        self._sent_events = 0
        self._server: asyncio.Server | None = None
        self._static = resources.files("gcs.dashboard") / "static"
        self._stack = contextlib.AsyncExitStack()

    @property
    def url(self) -> str:
        return f"http://{self.host}:{self.port}/"

    async def __aenter__(self) -> Dashboard:
        """Open the Zenoh session and bind the HTTP port (errors surface here, not later)."""
        await self._stack.__aenter__()
        try:
            self.client = await self._stack.enter_async_context(TelemetryClient(self.zenoh))
            self._server = await asyncio.start_server(self._handle, self.host, self.port)
            self._stack.push_async_callback(self._close_server)
            self.port = int(self._server.sockets[0].getsockname()[1])
        except BaseException:
            await self._stack.aclose()
            raise
        return self

    async def __aexit__(self, *exc: object) -> None:
        await self._stack.aclose()

    async def serve(self) -> None:
        """Follow the fleet and push frames until cancelled."""
        assert self.client is not None
        async with asyncio.TaskGroup() as group:
            group.create_task(self.client.run())
            group.create_task(self._push())

    async def _close_server(self) -> None:
        assert self._server is not None
        self._server.close()
        for queue in list(self._clients):
            with contextlib.suppress(asyncio.QueueFull):
                queue.put_nowait(None)             # ends that client's stream
        await self._server.wait_closed()

    async def _push(self) -> None:
        while True:
            await asyncio.sleep(self.push_s)
            if not self._clients or self.client is None:
                continue
            view = self.client.view
            message = dumps(frame(view, time.monotonic(), self._sent_events))
            self._sent_events = view.event_count
            for queue in list(self._clients):
                if queue.full():
                    queue.get_nowait()             # latest value wins
                queue.put_nowait(message)

    # ---- HTTP ----------------------------------------------------------------------------
    async def _handle(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        try:
            head = await asyncio.wait_for(reader.readuntil(b"\r\n\r\n"), 10.0)
            request, *lines = head[:MAX_REQUEST_BYTES].decode("latin-1").split("\r\n")
            method, path, *_ = request.split(" ", 2)
            path = path.split("?", 1)[0]
            if method == "POST" and path.startswith("/api/cmd/"):
                headers = _headers(lines)
                code, answer = await self._command(path.removeprefix("/api/cmd/"), headers,
                                                   await _body(reader, headers))
                await self._respond(writer, code, "application/json", dumps(answer).encode())
            elif method != "GET":
                await self._respond(writer, 405, "text/plain", b"GET, or POST /api/cmd/NAME\n")
            elif path == "/events":
                await self._stream(writer)
            elif path == "/api/frame":
                body = dumps(frame(self.client.view, time.monotonic())) if self.client \
                    else "{}"
                await self._respond(writer, 200, "application/json", body.encode())
            elif path == "/" or path.removeprefix("/static/") in STATIC:
                name = "index.html" if path == "/" else path.removeprefix("/static/")
                page = (self._static / name).read_bytes()
                await self._respond(writer, 200, STATIC[name], page)
            else:
                await self._respond(writer, 404, "text/plain", b"not found\n")
        except (asyncio.IncompleteReadError, asyncio.LimitOverrunError, TimeoutError,
                ConnectionError, ValueError):
            pass
        finally:
            writer.close()
            with contextlib.suppress(ConnectionError):
                await writer.wait_closed()

    @staticmethod
    async def _respond(writer: asyncio.StreamWriter, code: int, ctype: str,
                       body: bytes) -> None:
        writer.write(f"HTTP/1.1 {code} {REASONS[code]}\r\nContent-Type: {ctype}\r\n"
                     f"Content-Length: {len(body)}\r\nCache-Control: no-store\r\n"
                     f"Connection: close\r\n\r\n".encode() + body)
        await writer.drain()

    async def _stream(self, writer: asyncio.StreamWriter) -> None:
        queue: asyncio.Queue[str | None] = asyncio.Queue(CLIENT_QUEUE)
        writer.write(b"HTTP/1.1 200 OK\r\nContent-Type: text/event-stream\r\n"
                     b"Cache-Control: no-store\r\nConnection: keep-alive\r\n\r\n"
                     b"retry: 1000\n\n")
        self._clients.add(queue)
        try:
            if self.client is not None:           # the first frame has the trails so far
                queue.put_nowait(dumps(frame(self.client.view, time.monotonic(), trails=True)))
            while (message := await queue.get()) is not None:
                writer.write(f"data: {message}\n\n".encode())
                await writer.drain()
        finally:
            self._clients.discard(queue)

    async def _command(self, name: str, headers: dict[str, str],
                       body: bytes) -> tuple[int, dict[str, Any]]:
        """A POST /api/cmd/NAME: checked here, then asked of the service over Zenoh."""
        def refuse(code: int, error: str) -> tuple[int, dict[str, Any]]:
            return code, {"ok": False, "error": error}

        if name not in COMMANDS:
            return refuse(404, f"command: must be one of {', '.join(COMMANDS)}, got {name!r}")
        if headers.get("content-type", "").split(";")[0].strip() != "application/json":
            return refuse(415, "Content-Type: must be application/json")
        origin = headers.get("origin")
        if origin is not None and origin != f"http://{headers.get('host', '')}":
            return refuse(403, f"Origin: {origin} is not this dashboard's")
        try:
            vehicles = json.loads(body)["vehicles"]
        except (ValueError, KeyError, TypeError):
            return refuse(400, 'body: must be JSON {"vehicles": [ids]}')
        if not (isinstance(vehicles, list) and all(
                type(v) is int and 1 <= v <= 255 for v in vehicles)):
            return refuse(400, "vehicles: must be a list of system ids 1..255 (empty: all)")
        assert self.client is not None
        replied, answer = await self.client.command(name, vehicles)
        log.info("command %s %s: %s", name, vehicles or "all", answer)
        return (200 if replied else 503), answer


def _headers(lines: list[str]) -> dict[str, str]:
    """HTTP header lines -> {lower-case name: value}."""
    out = {}
    for line in lines:
        name, sep, value = line.partition(":")
        if sep:
            out[name.strip().lower()] = value.strip()
    return out


async def _body(reader: asyncio.StreamReader, headers: dict[str, str]) -> bytes:
    """The request body (Content-Length bytes, at most MAX_BODY_BYTES)."""
    length = int(headers.get("content-length", "0"))
    if not 0 <= length <= MAX_BODY_BYTES:
        raise ValueError(f"Content-Length: {length} out of 0..{MAX_BODY_BYTES}")
    return await asyncio.wait_for(reader.readexactly(length), 10.0) if length else b""
