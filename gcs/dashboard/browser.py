"""Drive the dashboard in a real headless Chromium (tests and the documentation figure).

Uses Python Playwright (PyPI ``playwright``, in the test extras) with Debian's ``chromium``
(``apt-get install chromium``; ``make browser-deps``): Playwright's own browser download is never
used, the page runs in ``/usr/bin/chromium`` with a fresh profile directory.
Also starts ``drca-gcs dashboard`` as its own process, as a user would.
"""

from __future__ import annotations

import asyncio
import contextlib
import sys
import tempfile
from collections.abc import AsyncIterator, Sequence
from typing import Any

from gcs.procs import terminate

CHROMIUM = "/usr/bin/chromium"
CHROMIUM_FLAGS = ("--headless", "--no-sandbox", "--disable-gpu",
                  "--disable-background-networking", "--disable-component-update",
                  "--disable-sync", "--no-first-run")
DASHBOARD_START_TIMEOUT_S = 20.0


@contextlib.asynccontextmanager
async def dashboard_process(zenoh_args: Sequence[str]) -> AsyncIterator[str]:
    """``python -m gcs dashboard --port 0 ZENOH_ARGS``; yields its URL; SIGTERM on exit."""
    proc = await asyncio.create_subprocess_exec(
        sys.executable, "-m", "gcs", "dashboard", "--port", "0", *zenoh_args,
        stdout=asyncio.subprocess.PIPE, stderr=asyncio.subprocess.PIPE)
    try:
        assert proc.stdout is not None and proc.stderr is not None
        async with asyncio.timeout(DASHBOARD_START_TIMEOUT_S):
            line = (await proc.stdout.readline()).decode().split()
        if line[:1] != ["dashboard"]:
            raise RuntimeError(f"dashboard did not start: {(await proc.stderr.read()).decode()}")
        yield line[1]
    finally:
        await terminate(proc, 10.0)


@contextlib.asynccontextmanager
async def chromium_page(url: str, width: int = 1400, height: int = 900) -> AsyncIterator[Any]:
    """A Playwright page on ``url`` in headless Debian Chromium with a fresh profile."""
    from playwright.async_api import async_playwright

    with tempfile.TemporaryDirectory(prefix="drca-chromium-") as profile:
        async with async_playwright() as pw:
            context = await pw.chromium.launch_persistent_context(
                profile, executable_path=CHROMIUM, headless=True, args=list(CHROMIUM_FLAGS),
                viewport={"width": width, "height": height})
            try:
                page = context.pages[0] if context.pages else await context.new_page()
                await page.goto(url)
                yield page
            finally:
                await context.close()


async def drawn_vehicles(page: Any) -> dict[int, dict[str, Any]]:
    """Vehicles as last drawn on the map: {id: {n, e, x, y, conflict, mode}} (window.__drca)."""
    raw = await page.evaluate("() => window.__drca ? window.__drca.vehicles : {}")
    return {int(k): v for k, v in raw.items()}


async def wait_until_moving(page: Any, ids: set[int], min_move_m: float = 0.3,
                            timeout_s: float = 30.0
                            ) -> tuple[dict[int, dict[str, Any]], dict[int, dict[str, Any]]]:
    """Wait until every vehicle in ``ids`` is drawn and has moved ``min_move_m`` horizontally
    on the map since first drawn; returns the first and the last drawn positions."""
    first: dict[int, dict[str, Any]] = {}
    async with asyncio.timeout(timeout_s):
        while True:
            now = await drawn_vehicles(page)
            for i, v in now.items():
                first.setdefault(i, v)
            if ids <= set(now) and all(
                    ((now[i]["n"] - first[i]["n"]) ** 2 + (now[i]["e"] - first[i]["e"]) ** 2)
                    ** 0.5 >= min_move_m for i in ids):
                return first, now
            await asyncio.sleep(0.25)
