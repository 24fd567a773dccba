"""``drca-gcs dashboard``: the live web dashboard, reading only from Zenoh (docs/telemetry.md)."""

from __future__ import annotations

import argparse
import asyncio
import signal
from typing import TYPE_CHECKING

from gcs.commands.common import EXIT_OK, add_command
from gcs.commands.telemetry_args import add_zenoh_flags, zenoh_from_args
from gcs.errors import GcsError

if TYPE_CHECKING:
    from gcs.dashboard.server import Dashboard

EXAMPLES = """\
drca-gcs dashboard --port 8080                       # the daemon or sim on tcp/127.0.0.1:7447
drca-gcs dashboard --zenoh-connect tcp/192.168.1.10:7447 --host 0.0.0.0
"""


def add_parser(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    parser = add_command(sub, "dashboard", "live web dashboard of a fleet's telemetry", EXAMPLES,
                         "Reads Zenoh (docs/telemetry.md), sends hold/land as Zenoh queries; "
                         "prints 'dashboard URL fleet F'.")
    add_zenoh_flags(parser)
    parser.add_argument("--host", default="127.0.0.1",
                        help="HTTP address to bind (default 127.0.0.1; 0.0.0.0 for the LAN)")
    parser.add_argument("--port", type=int, default=8080, help="HTTP port (default 8080)")
    parser.add_argument("--push-hz", type=float, default=10.0,
                        help="frames per second pushed to each browser (default 10)")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from gcs.dashboard.server import Dashboard

    if not 0 <= args.port <= 65535:
        raise GcsError(f"--port {args.port}: not a TCP port (0..65535)")
    if not args.push_hz > 0:
        raise GcsError(f"--push-hz must be > 0, got {args.push_hz:g}")
    dashboard = Dashboard(zenoh_from_args(args), host=args.host, port=args.port,
                          push_hz=args.push_hz)
    try:
        asyncio.run(_serve(dashboard))
    except OSError as exc:
        raise GcsError(f"--host {args.host} --port {args.port}: cannot listen: "
                       f"{exc.strerror or exc}") from None
    return EXIT_OK


async def _serve(dashboard: Dashboard) -> None:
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
