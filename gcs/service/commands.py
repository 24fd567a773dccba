"""Operator commands over Zenoh: queryables under ``drca/<fleet>/cmd/`` (docs/telemetry.md).

Two halves:

* :func:`check_request` is pure: every request is hostile until checked (size, UTF-8 JSON, an
  object with exactly the documented keys and types, vehicle ids in range, a mission that
  parses). A bad request is a :class:`Refused` with one line naming the field and the rule.
* :class:`CommandServer` declares one queryable per command on the service's Zenoh session; the
  callbacks (Zenoh threads) hand queries to the event loop through a ThreadBridge, where each is
  checked, carried out by :class:`~gcs.service.service.FleetService` and answered with JSON
  ``{"ok": bool, "error": str|null, ...}``. ``fly`` is answered once its vehicles are armed
  (or refused), without holding up the other commands.

Authentication and access control are the session's (gcs/io/zenoh_session.py): a hook point
is :attr:`CommandServer.authorize`, called with (command, query) before anything is parsed.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
import time
from collections.abc import Callable
from typing import Any

import zenoh

from gcs.errors import MissionParseError
from gcs.io.zenoh_session import Keys, ThreadBridge, dumps
from gcs.mission import parse_mission
from gcs.mission.limits import MAX_FILE_BYTES
from gcs.service.service import FleetService, Refused

log = logging.getLogger(__name__)

COMMANDS = ("fly", "abort", "hold", "land", "estop")
#: A request larger than this is refused unread [bytes] (a mission file's limit plus JSON).
MAX_REQUEST_BYTES = MAX_FILE_BYTES + 4096
#: Most vehicle ids one request may name (MAVLink system ids are 1..255).
MAX_VEHICLES = 255
#: Keys of each request, with their type (all required).
REQUEST_KEYS: dict[str, dict[str, type]] = {
    "fly": {"mission": str, "path": str}, "abort": {"run": str},
    "hold": {"vehicles": list}, "land": {"vehicles": list}, "estop": {"vehicles": list},
}


def check_request(command: str, payload: bytes) -> dict[str, Any]:
    """The checked request (``fly``: with its parsed ``Mission`` under ``"parsed"``)."""
    if command not in REQUEST_KEYS:
        raise Refused(f"command: {command!r} is not one of {', '.join(COMMANDS)}")
    if len(payload) > MAX_REQUEST_BYTES:
        raise Refused(f"request: {len(payload)} bytes, more than {MAX_REQUEST_BYTES}")
    try:
        request = json.loads(payload.decode("utf-8"))
    except (UnicodeDecodeError, ValueError, RecursionError) as exc:
        raise Refused(f"request: not UTF-8 JSON ({type(exc).__name__})") from None
    if not isinstance(request, dict):
        raise Refused(f"request: must be a JSON object, got {type(request).__name__}")
    expected = REQUEST_KEYS[command]
    unknown = sorted(set(request) - set(expected))
    if unknown:
        raise Refused(f"request: unknown key(s) {unknown} (expected {sorted(expected)})")
    for key, kind in expected.items():
        if key not in request:
            raise Refused(f"{key}: required")
        if not isinstance(request[key], kind):
            raise Refused(f"{key}: must be a {kind.__name__}, got {type(request[key]).__name__}")
    if "vehicles" in expected:
        request["vehicles"] = _vehicle_ids(request["vehicles"])
    if command == "abort" and not 0 < len(request["run"]) <= 200:
        raise Refused("run: must be 1..200 characters")
    if command == "fly":
        request["parsed"] = _mission(request["mission"], request["path"])
    return dict(request)


def _vehicle_ids(value: list[Any]) -> list[int]:
    if len(value) > MAX_VEHICLES:
        raise Refused(f"vehicles: at most {MAX_VEHICLES} ids, got {len(value)}")
    for v in value:
        if isinstance(v, bool) or not isinstance(v, int) or not 1 <= v <= 255:
            raise Refused(f"vehicles: each must be an integer 1..255, got {v!r}")
    return sorted(set(value))


def _mission(text: str, path: str) -> Any:
    name = path.rsplit("/", 1)[-1]
    if not 0 < len(name) <= 200 or not name.endswith(".mission") \
            or not all(c.isalnum() or c in "._-" for c in name):
        raise Refused(f"path: {path[:80]!r}: a file name NAME.mission of letters, digits "
                      "and ._- (at most 200)")
    try:
        return parse_mission(text, name)
    except MissionParseError as exc:
        raise Refused(f"mission: {exc}") from None


Authorize = Callable[[str, zenoh.Query], str | None]
"""(command, query) -> None to accept, or the one-line reason to refuse."""


Arrival = tuple[str, zenoh.Query, float]
"""(command, query, when it arrived [s; Unix]): what a queryable hands the event loop."""


def _to_bridge(bridge: ThreadBridge[Arrival], command: str) -> Callable[[zenoh.Query], None]:
    """The queryable callback of one command (it runs on Zenoh's thread)."""
    return lambda query: bridge.push((command, query, time.time()))


class CommandServer:
    """The ``cmd/*`` queryables of one service; see the module docstring."""

    def __init__(self, session: zenoh.Session, keys: Keys, service: FleetService) -> None:
        self.session, self.keys, self.service = session, keys, service
        self.authorize: Authorize = lambda command, query: None
        """Hook for access control (engineer ops): refuse before parsing."""
        self.handled: dict[str, int] = dict.fromkeys(COMMANDS, 0)
        self.refused = 0
        self._bridge: ThreadBridge[Arrival] | None = None
        self._queryables: list[Any] = []

    def key(self, command: str) -> str:
        return self.keys.command(command)

    async def run(self) -> None:
        """Declare the queryables and answer queries until cancelled."""
        self._bridge = ThreadBridge(asyncio.get_running_loop())
        bridge = self._bridge
        try:
            for command in COMMANDS:
                self._queryables.append(self.session.declare_queryable(
                    self.key(command), _to_bridge(bridge, command)))
            async with asyncio.TaskGroup() as group:
                while True:
                    for command, query, rx_unix_s in await bridge.batch():
                        if command == "fly":       # arming takes seconds: its own task
                            group.create_task(self._answer(command, query, rx_unix_s))
                        else:
                            await self._answer(command, query, rx_unix_s)
        finally:
            for q in self._queryables:
                with contextlib.suppress(zenoh.ZError):
                    q.undeclare()
            self._queryables.clear()

    async def _answer(self, command: str, query: zenoh.Query, rx_unix_s: float) -> None:
        try:
            reply = {**await self.handle(command, query), "received_unix_s": rx_unix_s}
        except Exception as exc:   # a bug here must never take the service down
            log.exception("command %s failed", command)
            reply = {"ok": False, "error": f"internal error: {type(exc).__name__}: {exc}",
                     "received_unix_s": rx_unix_s}
        try:
            query.reply(query.key_expr, dumps(reply), encoding=zenoh.Encoding.APPLICATION_JSON)
        except zenoh.ZError as exc:        # the querier went away
            log.debug("reply to %s failed: %s", command, exc)
        finally:
            query.drop()

    async def handle(self, command: str, query: zenoh.Query) -> dict[str, Any]:
        """Check and carry out one query; the JSON reply."""
        refusal = self.authorize(command, query)
        payload = query.payload.to_bytes() if query.payload is not None else b""
        try:
            if refusal is not None:
                raise Refused(refusal)
            request = check_request(command, payload)
            reply = await self._carry_out(command, request)
        except Refused as exc:
            self.refused += 1
            log.warning("cmd/%s refused: %s", command, exc)
            reply = {"ok": False, "error": str(exc)}
            if command == "fly":
                reply.update(run=None, code="refused")
            return reply
        self.handled[command] += 1
        return {"ok": True, "error": None, **reply}

    async def _carry_out(self, command: str, request: dict[str, Any]) -> dict[str, Any]:
        service = self.service
        if command == "fly":
            run_id = await service.submit(request["parsed"])
            return {"run": run_id, "code": "accepted"}
        if command == "abort":
            return {"run": request["run"], "summary": service.abort(request["run"])}
        vehicles = request["vehicles"]
        done = {"hold": service.hold, "land": service.land, "estop": service.estop}[command]
        return {"vehicles": done(vehicles)}
