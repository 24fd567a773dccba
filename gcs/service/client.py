"""The command-line side of the fleet service: one Zenoh session, a query, replies as JSON.

Used by ``drca-gcs fly/status/abort/hold/land/estop`` (gcs/commands/fleet.py). The session is
a peer with multicast scouting off that connects to the service's endpoint: ``--zenoh-connect``,
else the config's ``[zenoh] connect`` or ``listen`` endpoints, else ``tcp/127.0.0.1:7447``.
"""

from __future__ import annotations

import asyncio
import contextlib
import dataclasses
import json
import threading
from collections.abc import AsyncIterator
from typing import Any

import zenoh

from gcs.errors import GcsError
from gcs.io.telemetry_client import query_json
from gcs.io.zenoh_session import Keys, ThreadBridge, open_session
from gcs.settings import DEFAULT_ZENOH_ENDPOINT, ZenohSettings


class NoService(GcsError):
    """No fleet service answered within the timeout."""


def client_settings(fleet: str, endpoints: tuple[str, ...],
                    base: ZenohSettings | None = None) -> ZenohSettings:
    """A peer that connects to ``endpoints`` and never listens (the service may listen on this
    host); everything else (e.g. authentication) from ``base``, the config's ``[zenoh]``."""
    return dataclasses.replace(base or ZenohSettings(), enabled=True, fleet=fleet, mode="peer",
                               connect=endpoints or (DEFAULT_ZENOH_ENDPOINT,), listen=(),
                               multicast_scouting=False)


class ServiceClient:
    """Requests to one fleet's service, and a subscription to its run progress."""

    def __init__(self, session: zenoh.Session, keys: Keys) -> None:
        self.session, self.keys = session, keys

    async def request(self, command: str, body: dict[str, Any], timeout_s: float
                      ) -> dict[str, Any]:
        replied, reply = await asyncio.to_thread(query_json, self.session,
                                                 self.keys.command(command), body, timeout_s)
        if not replied:
            raise NoService(f"no fleet service on drca/{self.keys.fleet}/ answered "
                            f"cmd/{command} within {timeout_s:g} s")
        return reply

    async def status(self, timeout_s: float) -> dict[str, Any] | None:
        replied, reply = await asyncio.to_thread(query_json, self.session, self.keys.status,
                                                 None, timeout_s)
        return reply if replied and reply.get("ok") is not False else None

    @contextlib.asynccontextmanager
    async def runs(self) -> AsyncIterator[ThreadBridge[dict[str, Any]]]:
        """Every message put on ``run/*`` from now on (decoded JSON objects)."""
        bridge: ThreadBridge[dict[str, Any]] = ThreadBridge(asyncio.get_running_loop())
        lock = threading.Lock()

        def on_sample(sample: zenoh.Sample) -> None:
            with lock, contextlib.suppress(ValueError):
                message = json.loads(sample.payload.to_bytes())
                if isinstance(message, dict):
                    bridge.push(message)

        sub = self.session.declare_subscriber(self.keys.run("*"), on_sample)
        try:
            yield bridge
        finally:
            with contextlib.suppress(zenoh.ZError):
                sub.undeclare()


@contextlib.asynccontextmanager
async def service_client(settings: ZenohSettings) -> AsyncIterator[ServiceClient]:
    async with open_session(settings) as session:
        yield ServiceClient(session, Keys(settings.fleet))
