"""``drca-gcs run --config FILE [--mission MISSION]``: the daemon, on real or simulated vehicles."""

from __future__ import annotations

import argparse
import asyncio
import logging
import signal
from pathlib import Path

from gcs.commands.common import EXIT_OK, EXIT_RUN_FAILED
from gcs.commands.sim import print_summary
from gcs.errors import ConfigError


def add_parser(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser("run", help="run the ground-station daemon")
    parser.add_argument("--config", type=Path, required=True, help="TOML config (docs/config.md)")
    parser.add_argument("--mission", type=Path, help="mission to fly (default: gcs.mission)")
    parser.add_argument("--log", type=Path, help="flight log path (default: LOG_DIR/MISSION.mcap)")
    parser.add_argument("--json", action="store_true", help="print one JSON summary object")
    parser.add_argument("-v", "--verbose", action="store_true")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from gcs.mission import load_mission
    from gcs.settings import load_settings

    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING,
                        format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    settings = load_settings(args.config)
    mission_path = args.mission or settings.mission
    if mission_path is None:
        raise ConfigError(f"{args.config}: no mission: give --mission or set gcs.mission")
    mission = load_mission(mission_path)
    log_path = args.log or settings.log_dir / f"{mission.name}.mcap"
    summary = asyncio.run(_run(settings, mission, log_path))
    print_summary(summary, as_json=args.json)
    return EXIT_OK if summary["completed"] and summary["collisions"] == 0 else EXIT_RUN_FAILED


async def _run(settings, mission, log_path: Path) -> dict:
    from gcs.app import run_daemon

    stop = asyncio.Event()
    loop = asyncio.get_running_loop()
    for sig in (signal.SIGINT, signal.SIGTERM):
        loop.add_signal_handler(sig, stop.set)
    try:
        return await run_daemon(settings, mission, log_path=log_path, stop=stop)
    finally:
        for sig in (signal.SIGINT, signal.SIGTERM):
            loop.remove_signal_handler(sig)
