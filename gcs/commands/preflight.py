"""``drca-gcs preflight --config FILE``: fly each vehicle a small known motion, check frames."""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import json
import sys
from dataclasses import asdict
from pathlib import Path

from gcs.commands.common import EXIT_OK, EXIT_RUN_FAILED
from gcs.errors import ConfigError


def add_parser(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser("preflight", help="check each vehicle's frames with a small motion")
    parser.add_argument("--config", type=Path, required=True)
    parser.add_argument("--vehicle", type=int, action="append", default=[],
                        help="only these system ids (repeatable; default all)")
    parser.add_argument("--json", action="store_true")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from gcs.io.mavlink.transport import unsigned_warning
    from gcs.settings import load_settings

    settings = load_settings(args.config)
    if settings.mocap.source == "none":
        raise ConfigError(f"{args.config}: preflight needs a mocap source (mocap.source)")
    vehicles = [v for v in settings.vehicles if not args.vehicle or v.system_id in args.vehicle]
    if not vehicles:
        raise ConfigError(f"--vehicle {args.vehicle}: none of these is in {args.config}")
    warning = unsigned_warning({v.system_id: v.endpoint for v in vehicles},
                               settings.signing_key is not None)
    if warning is not None:
        print(f"drca-gcs: warning: {warning}", file=sys.stderr)
    results = asyncio.run(_run(settings, vehicles))
    if args.json:
        print(json.dumps([asdict(r) for r in results]))
    else:
        for r in results:
            print(f"vehicle {r.vehicle} {r.leg:5s} moved {r.moved_ne_m} m (NE), "
                  f"{r.angle_deg:5.1f} deg off, velocity error {r.velocity_error_m_s:.2f} m/s: "
                  f"{r.reason}")
    return EXIT_OK if all(r.ok for r in results) else EXIT_RUN_FAILED


async def _run(settings, vehicles):
    from gcs.app import heartbeats, open_adapters
    from gcs.clock import MonotonicClock
    from gcs.preflight import PreflightOptions, check_vehicle

    clock = MonotonicClock()
    results = []
    async with contextlib.AsyncExitStack() as stack:
        links, tracker, tlog = await open_adapters(stack, settings, vehicles, clock,
                                                   settings.log_dir / "preflight.tlog")
        for link in links:      # outside the task group: a timeout is one line, not a group
            await link.wait_heartbeat(settings.connect_timeout_s)
        async with asyncio.TaskGroup() as group:
            beat = group.create_task(heartbeats(links, tlog))
            try:
                for index, link in enumerate(links):
                    results += await check_vehicle(link, tracker, index, PreflightOptions())
            finally:
                beat.cancel()
    return results
