"""The dashboard's hold / land / land-all buttons, in real headless Chromium (Debian's), against
a stand-in for the service's command queryables (``drca/<fleet>/cmd/hold``, ``.../land``;
the service itself is ``drca-gcs serve``, tested on its own).

The stand-in is a Zenoh session in the test: it listens on a run-time port, publishes one
vehicle's state so the table has a row, and records every query it answers.
"""

from __future__ import annotations

import asyncio
import json
import shutil
import threading
import urllib.error
import urllib.request
from typing import Any

import pytest
import zenoh

from gcs.dashboard.browser import CHROMIUM, chromium_page, dashboard_process
from gcs.io.telemetry_client import send_command
from gcs.io.zenoh_session import Keys
from tests.integration.zenoh_helpers import FLEET, endpoint, session_config

pytestmark = [pytest.mark.integration, pytest.mark.asyncio, pytest.mark.timeout(90)]
KEYS = Keys(FLEET)


class StandInService:
    """Answers hold with ok, land with a refusal naming the vehicles; records the payloads."""

    def __init__(self, session: zenoh.Session) -> None:
        self.queries: list[tuple[str, Any]] = []
        self._lock = threading.Lock()
        for name in ("hold", "land"):
            session.declare_queryable(KEYS.command(name), self._answer(name))

    def _answer(self, name: str):
        def on_query(query: zenoh.Query) -> None:
            body = json.loads(query.payload.to_bytes()) if query.payload is not None else None
            with self._lock:
                self.queries.append((name, body))
            reply = {"ok": True, "error": None} if name == "hold" else \
                {"ok": False, "error": f"vehicles {body['vehicles']}: not in the service"}
            query.reply(KEYS.command(name), json.dumps(reply))
        return on_query

    def seen(self) -> list[tuple[str, Any]]:
        with self._lock:
            return list(self.queries)


async def _until(predicate, timeout_s: float = 10.0) -> None:
    async with asyncio.timeout(timeout_s):
        while not await predicate():
            await asyncio.sleep(0.1)


async def _confirm(page: Any, button: str, answer: str) -> str:
    """Click ``button``, read the confirmation dialog, answer it ("yes" or "no")."""
    await page.click(button)
    await page.wait_for_selector("#confirm[open]")
    text = await page.inner_text("#confirm-text")
    await page.click(f"#confirm-{answer}")
    return text


def _post(url: str, body: bytes, headers: dict[str, str]) -> tuple[int, dict[str, Any]]:
    request = urllib.request.Request(url, data=body, headers=headers, method="POST")
    try:
        with urllib.request.urlopen(request, timeout=10) as response:
            return response.status, json.loads(response.read())
    except urllib.error.HTTPError as exc:
        with exc:
            return exc.code, json.loads(exc.read())


async def test_buttons_confirm_then_query_the_service_and_show_its_reply():
    assert shutil.which(CHROMIUM), f"{CHROMIUM} missing: run `make browser-deps` (as root)"
    service_ep = endpoint()
    with zenoh.open(session_config("peer", listen=service_ep)) as session:
        service = StandInService(session)
        state = session.declare_publisher(KEYS.state(2))
        async with dashboard_process(["--zenoh-connect", service_ep, "--fleet", FLEET]) as url, \
                chromium_page(url) as page:
            async def row_2_shown() -> bool:
                state.put(json.dumps({"id": 2, "pos_ned_m": [1.0, 2.0, -1.0], "armed": True}))
                return await page.locator('#vehicles tr[data-id="2"]').count() == 1
            await _until(row_2_shown)

            asked_all = await _confirm(page, "#land-all", "no")          # cancelled: nothing sent
            await asyncio.sleep(0.5)
            assert service.seen() == []

            asked_hold = await _confirm(page, "#hold-all", "yes")
            await page.wait_for_function("() => window.__drca.commands.length === 1")
            hold_result = await page.inner_text("#cmd-result")

            asked_land = await _confirm(page, '#vehicles tr[data-id="2"] button[data-cmd=land]',
                                        "yes")
            await page.wait_for_function("() => window.__drca.commands.length === 2")
            land_result = await page.inner_text("#cmd-result")
            result_class = await page.get_attribute("#cmd-result", "class")

            api = url + "api/cmd/land"                       # the endpoint's own checks
            plain = await asyncio.to_thread(_post, api, b'{"vehicles": []}',
                                            {"Content-Type": "text/plain"})
            foreign = await asyncio.to_thread(_post, api, b'{"vehicles": []}',
                                              {"Content-Type": "application/json",
                                               "Origin": "http://evil.example"})
            bad = await asyncio.to_thread(_post, api, b'{"vehicles": [0]}',
                                          {"Content-Type": "application/json"})
            unknown = await asyncio.to_thread(_post, url + "api/cmd/estop", b'{"vehicles": []}',
                                              {"Content-Type": "application/json"})
    assert asked_all == "LAND ALL vehicles?"
    assert (asked_hold, asked_land) == ("HOLD ALL vehicles?", "LAND vehicle 2?")
    assert service.seen() == [("hold", {"vehicles": []}), ("land", {"vehicles": [2]})]
    assert hold_result == "hold ALL vehicles: accepted"
    assert land_result == "land vehicle 2: FAILED: vehicles [2]: not in the service"
    assert result_class == "fail"
    assert plain == (415, {"ok": False, "error": "Content-Type: must be application/json"})
    assert foreign[0] == 403 and "evil.example" in foreign[1]["error"]
    assert bad == (400, {"ok": False,
                         "error": "vehicles: must be a list of system ids 1..255 (empty: all)"})
    assert unknown[0] == 404 and "hold, land" in unknown[1]["error"]


async def test_no_service_is_a_reply_saying_so():
    with zenoh.open(session_config("peer", listen=endpoint())) as session:
        replied, answer = await asyncio.to_thread(send_command, session, KEYS, "hold", [1], 0.5)
    assert not replied and answer["ok"] is False
    assert answer["error"] == ("drca/test/cmd/hold: no reply within 0.5 s "
                               "(is the service, drca-gcs serve, running?)")
