"""The web dashboard in real headless Chromium (Debian's) during a networked mission.

Chromium comes from ``make browser-deps`` (apt), a prerequisite of ``make test``; without it
the test fails, naming the missing binary.
"""

from __future__ import annotations

import asyncio
import shutil
from pathlib import Path

import pytest

from gcs.dashboard.browser import CHROMIUM, chromium_page, dashboard_process, wait_until_moving
from gcs.mission import load_mission
from gcs.sim.networked import run_networked
from tests.integration.zenoh_helpers import FLEET, daemon_zenoh, endpoint

pytestmark = [pytest.mark.integration, pytest.mark.asyncio, pytest.mark.timeout(120)]
MISSION = Path(__file__).resolve().parents[2] / "missions" / "scenario1_head_on.mission"


async def test_dashboard_draws_every_vehicle_moving(tmp_path):
    assert shutil.which(CHROMIUM), f"{CHROMIUM} missing: run `make browser-deps` (as root)"
    daemon_ep = endpoint()
    stop = asyncio.Event()
    daemon = asyncio.create_task(run_networked(
        load_mission(MISSION), log_path=tmp_path / "r.mcap",
        zenoh=daemon_zenoh(listen=daemon_ep), stop=stop))
    try:
        async with dashboard_process(["--zenoh-connect", daemon_ep, "--no-multicast",
                                      "--fleet", FLEET]) as url, chromium_page(url) as page:
            first, last = await wait_until_moving(page, {1, 2}, timeout_s=40.0)
            rows = await page.eval_on_selector_all("#vehicles tbody tr",
                                                   "rows => rows.map(r => r.dataset.id)")
            size = await page.evaluate("() => [document.getElementById('map').width, "
                                       "document.getElementById('map').height]")
            header = await page.inner_text("header")
            scale_m = await page.evaluate("() => window.__drca.scale_m")
            await page.screenshot(path=str(tmp_path / "dashboard.png"), full_page=True)
    finally:
        stop.set()
        summary = await daemon
    assert summary["collisions"] == 0
    assert sorted(rows) == ["1", "2"]
    for v in last.values():
        assert 0 <= v["x"] <= size[0] and 0 <= v["y"] <= size[1]
    for i in (1, 2):                                 # drawn where the state says, and moving
        assert (last[i]["x"], last[i]["y"]) != (first[i]["x"], first[i]["y"])
    assert "daemon: alive" in header and "scenario1_head_on" in header
    assert scale_m in (0.5, 1, 2, 5, 10, 20, 50, 100)          # the map has a scale bar
    png = (tmp_path / "dashboard.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 20_000
