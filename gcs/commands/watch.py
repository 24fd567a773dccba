"""``drca-gcs watch``: a terminal view of a fleet's telemetry from Zenoh (docs/telemetry.md)."""

from __future__ import annotations

import argparse
import asyncio
import signal
import time
from typing import TYPE_CHECKING

from gcs.commands.common import EXIT_OK, EXIT_RUN_FAILED, add_command
from gcs.commands.telemetry_args import add_zenoh_flags, zenoh_from_args

if TYPE_CHECKING:
    from collections.abc import Callable

    from gcs.io.telemetry_client import FleetView, TelemetryClient

EXAMPLES = """\
drca-gcs watch
drca-gcs watch --zenoh-connect tcp/10.0.0.5:7447 --once --timeout-s 3
"""


def add_parser(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    parser = add_command(sub, "watch", "terminal view of a fleet's telemetry", EXAMPLES,
                         "The dashboard's data as a rich table, from Zenoh only.")
    add_zenoh_flags(parser)
    parser.add_argument("--refresh-hz", type=float, default=4.0, help="redraws per second")
    parser.add_argument("--once", action="store_true",
                        help="print one frame once every vehicle is heard (or after "
                             "--timeout-s), then exit (1 if nothing was heard)")
    parser.add_argument("--timeout-s", type=float, default=5.0, help="--once: wait this long")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    return asyncio.run(_watch(args))


async def _watch(args: argparse.Namespace) -> int:
    from rich.console import Console
    from rich.live import Live

    from gcs.dashboard.terminal import render, render_text
    from gcs.io.telemetry_client import running_client

    stop = asyncio.Event()
    loop = asyncio.get_running_loop()
    for sig in (signal.SIGINT, signal.SIGTERM):
        loop.add_signal_handler(sig, stop.set)
    try:
        async with running_client(zenoh_from_args(args)) as client:
            if args.once:
                return await _once(client, args.timeout_s, render_text)
            with Live(render(client.view, time.monotonic()), console=Console(),
                      auto_refresh=False) as live:
                while not stop.is_set():
                    live.update(render(client.view, time.monotonic()), refresh=True)
                    try:
                        async with asyncio.timeout(1.0 / args.refresh_hz):
                            await stop.wait()
                    except TimeoutError:
                        pass
        return EXIT_OK
    finally:
        for sig in (signal.SIGINT, signal.SIGTERM):
            loop.remove_signal_handler(sig)


async def _once(client: TelemetryClient, timeout_s: float,
                render_text: Callable[[FleetView, float], str]) -> int:
    deadline = time.monotonic() + timeout_s
    view = client.view
    while time.monotonic() < deadline:
        expected = {v["id"] for v in (view.status or {}).get("vehicles", [])}
        heard = {i for i, v in view.vehicles.items() if v.state is not None and v.drca}
        if expected and expected <= heard:
            break
        await asyncio.sleep(0.1)
    print(render_text(view, time.monotonic()), end="")
    return EXIT_OK if view.vehicles else EXIT_RUN_FAILED
