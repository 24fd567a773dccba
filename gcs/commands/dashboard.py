"""``drca-gcs dashboard``: the live web dashboard, reading only from Zenoh (docs/telemetry.md)."""

from __future__ import annotations

import argparse
import asyncio
import signal

from gcs.commands.common import EXIT_OK
from gcs.commands.telemetry_args import add_zenoh_flags, zenoh_from_args


def add_parser(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser("dashboard", help="live web dashboard of a fleet's telemetry")
    add_zenoh_flags(parser)
    parser.add_argument("--host", default="127.0.0.1",
                        help="HTTP address to bind (default 127.0.0.1; 0.0.0.0 for the LAN)")
    parser.add_argument("--port", type=int, default=8080, help="HTTP port (default 8080)")
    parser.add_argument("--push-hz", type=float, default=10.0,
                        help="frames per second pushed to each browser (default 10)")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from gcs.dashboard.server import Dashboard

    dashboard = Dashboard(zenoh_from_args(args), host=args.host, port=args.port,
                          push_hz=args.push_hz)
    asyncio.run(_serve(dashboard))
    return EXIT_OK


async def _serve(dashboard) -> None:
    stop = asyncio.Event()
    loop = asyncio.get_running_loop()
    for sig in (signal.SIGINT, signal.SIGTERM):
        loop.add_signal_handler(sig, stop.set)
    try:
        async with dashboard, asyncio.TaskGroup() as group:
            print(f"dashboard {dashboard.url} fleet {dashboard.zenoh.fleet}", flush=True)
            serving = group.create_task(dashboard.serve())
            await stop.wait()
            serving.cancel()
    finally:
        for sig in (signal.SIGINT, signal.SIGTERM):
            loop.remove_signal_handler(sig)
