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


async def _row_texts(page) -> dict[str, dict[str, str]]:
    """The vehicle table: {id: {cell class: text}} for the named cells."""
    return await page.evaluate("""() => Object.fromEntries([...document.querySelectorAll(
        '#vehicles tbody tr')].map(r => [r.dataset.id, Object.fromEntries(
        ['armed', 'ap', 'battery', 'rx'].map(c => [c, r.querySelector('td.' + c).textContent]))
        ]))""")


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
            flying = await _row_texts(page)
            trails = await page.evaluate("() => Object.fromEntries(Object.entries("
                                         "window.__drca.trails).map(([k, t]) => [k, t.length]))")
            await page.screenshot(path=str(tmp_path / "dashboard.png"), full_page=True)
            stop.set()                                 # the daemon holds, lands, exits
            summary = await daemon
            await page.wait_for_function(
                "() => document.getElementById('daemon').textContent.includes('OFFLINE')",
                timeout=10_000)
            await page.wait_for_function(
                "() => document.querySelectorAll('#vehicles tr.stale').length === 2",
                timeout=10_000)
            gone_header = await page.inner_text("header")
            gone = await _row_texts(page)
    finally:
        stop.set()
        summary = await daemon
    assert summary["collisions"] == 0
    for i in ("1", "2"):                # what the autopilot says, as sitl-mock (PX4) says it
        assert flying[i]["armed"] == "ARMED" and flying[i]["ap"] == "OFFBOARD", flying[i]
        assert flying[i]["battery"].endswith(" V") and "%" in flying[i]["battery"]
        assert not flying[i]["rx"].startswith("stale")
        assert trails[i] >= 5              # moved >= 0.3 m by then: a trail point per 5 cm
        assert gone[i]["rx"].startswith("stale ")      # old state, shown as old
    assert "daemon: OFFLINE" in gone_header and "last known: flying" in gone_header
    assert sorted(rows) == ["1", "2"]
    for v in last.values():
        assert 0 <= v["x"] <= size[0] and 0 <= v["y"] <= size[1]
    for i in (1, 2):                                 # drawn where the state says, and moving
        assert (last[i]["x"], last[i]["y"]) != (first[i]["x"], first[i]["y"])
    assert "daemon: alive" in header and "scenario1_head_on" in header
    assert scale_m in (0.5, 1, 2, 5, 10, 20, 50, 100)          # the map has a scale bar
    png = (tmp_path / "dashboard.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 20_000
