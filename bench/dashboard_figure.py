"""docs/figures/dashboard.png: the web dashboard in headless Chromium during scenario 4.

sitl-mock and the daemon fly the four-vehicle scenario over loopback (Zenoh peer mode, an
explicit 127.0.0.1 endpoint, no multicast); ``drca-gcs dashboard`` runs as its own process and
Debian's chromium takes the screenshot while vehicles are in conflict (or after --wait-s).

    .venv/bin/python bench/dashboard_figure.py [--out docs/figures/dashboard.png]
"""

from __future__ import annotations

import argparse
import asyncio
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from bench.report import stop_children_on_sigterm
from gcs.dashboard.browser import chromium_page, dashboard_process, drawn_vehicles
from gcs.io.ports import free_tcp_port
from gcs.mission import load_mission
from gcs.settings import ZenohSettings
from gcs.sim.networked import run_networked

ROOT = Path(__file__).resolve().parent.parent
MISSION = ROOT / "missions" / "scenario4_four_vehicle.mission"


async def capture(out: Path, wait_s: float) -> None:
    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    zenoh = ZenohSettings(enabled=True, fleet="lab", listen=(endpoint,),
                          multicast_scouting=False)
    stop = asyncio.Event()
    with tempfile.TemporaryDirectory() as tmp:
        daemon = asyncio.create_task(run_networked(
            load_mission(MISSION), log_path=Path(tmp) / "fig.mcap", zenoh=zenoh, stop=stop))
        try:
            async with dashboard_process(["--zenoh-connect", endpoint, "--no-multicast"]) as url, \
                    chromium_page(url) as page:
                deadline = time.monotonic() + wait_s
                while time.monotonic() < deadline:
                    drawn = await drawn_vehicles(page)
                    if sum(v["conflict"] for v in drawn.values()) >= 2:
                        break                             # mid-manoeuvre
                    await asyncio.sleep(0.2)
                out.parent.mkdir(parents=True, exist_ok=True)
                await page.screenshot(path=str(out), full_page=True)
        finally:
            stop.set()
            await daemon
    print(f"wrote {out}")


def main() -> None:
    stop_children_on_sigterm()
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=ROOT / "docs" / "figures" / "dashboard.png")
    parser.add_argument("--wait-s", type=float, default=40.0)
    args = parser.parse_args()
    asyncio.run(capture(args.out, args.wait_s))


if __name__ == "__main__":
    main()
