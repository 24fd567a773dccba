"""``drca-gcs preflight --config FILE``: fly each vehicle a small known motion, check frames."""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import json
import sys
from dataclasses import asdict
from pathlib import Path
from typing import TYPE_CHECKING

from gcs.commands.common import EXIT_OK, EXIT_RUN_FAILED, add_command, run_log_path
from gcs.errors import ConfigError, GcsError, LinkTimeout

if TYPE_CHECKING:
    from gcs.preflight import LegResult
    from gcs.settings import Settings, VehicleSettings

EXAMPLES = """\
drca-gcs preflight --config config/lab.toml
drca-gcs preflight --config config/lab.toml --vehicle 2 --json
"""


def add_parser(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    parser = add_command(sub, "preflight", "check each vehicle's frames with a small motion",
                         EXAMPLES, "Each vehicle in turn flies 0.45 m north and 0.45 m east; "
                         "mocap must see it move that way and agree with its reported "
                         "velocity. Exit 1 on a failed leg, 2 when a vehicle does not answer.")
    parser.add_argument("--config", type=Path, required=True, help="TOML config (docs/config.md)")
    parser.add_argument("--vehicle", type=int, action="append", default=[], metavar="ID",
                        help="only these system ids (repeatable; default all)")
    parser.add_argument("--json", action="store_true", help="print one JSON list of the legs")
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


async def _run(settings: Settings, vehicles: list[VehicleSettings]) -> list[LegResult]:
    from gcs.app import heartbeats, open_adapters
    from gcs.clock import MonotonicClock
    from gcs.preflight import PreflightOptions, check_vehicle

    clock = MonotonicClock()
    results: list[LegResult] = []
    async with contextlib.AsyncExitStack() as stack:
        tlog_path = run_log_path(settings.log_dir, "preflight", "check").with_suffix(".tlog")
        links, tracker, tlog = await open_adapters(stack, settings, vehicles, clock, tlog_path)
        assert tracker is not None          # run() refused a config without a mocap source
        for link in links:      # outside the task group: a timeout is one line, not a group
            try:
                await link.wait_heartbeat(settings.connect_timeout_s)
            except LinkTimeout as exc:
                raise GcsError(f"preflight: {exc} (is the vehicle on?)") from None
        async with asyncio.TaskGroup() as group:
            beat = group.create_task(heartbeats(links, tlog))
            try:
                for index, link in enumerate(links):
                    results += await check_vehicle(link, tracker, index, PreflightOptions(),
                                                   settings.ready_timeout_s)
            finally:
                beat.cancel()
    return results
