"""``drca-gcs run --config FILE [--mission MISSION]``: the daemon, on real or simulated vehicles.

SIGINT/SIGTERM: every vehicle holds, then lands (``on_shutdown``); the log is closed and the
command exits 130. A second Ctrl-C interrupts at once.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import signal
import sys
from collections.abc import AsyncIterator
from pathlib import Path
from typing import TYPE_CHECKING, Any

from gcs.commands.common import (
    EXIT_INTERRUPTED,
    EXIT_OK,
    EXIT_RUN_FAILED,
    add_command,
    link_latest,
    run_log_path,
)
from gcs.errors import ConfigError

if TYPE_CHECKING:
    from gcs.mission import Mission
    from gcs.settings import Settings

EXAMPLES = """\
drca-gcs run --config config/lab.toml -v
drca-gcs run --config config/lab.toml --mission missions/scenario1_head_on.mission --json
"""


def add_parser(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    parser = add_command(sub, "run", "run the ground-station daemon on the configured vehicles",
                         EXAMPLES, "Start: heartbeat, position, offboard and arm for every "
                         "vehicle, or nothing flies; Ctrl-C holds, lands, exits 130.")
    parser.add_argument("--config", type=Path, required=True, help="TOML config (docs/config.md)")
    parser.add_argument("--mission", type=Path, help="mission to fly (default: gcs.mission)")
    parser.add_argument("--log", type=Path, metavar="FILE",
                        help="flight log path (default: LOG_DIR/MISSION_run_UTC.mcap)")
    parser.add_argument("--json", action="store_true", help="print one JSON summary object")
    parser.set_defaults(func=run)


@contextlib.asynccontextmanager
async def stop_on_signals() -> AsyncIterator[asyncio.Event]:
    """An Event set by the first SIGINT/SIGTERM; the second SIGINT raises KeyboardInterrupt."""
    stop = asyncio.Event()
    loop = asyncio.get_running_loop()

    def first() -> None:
        print("drca-gcs: stopping: every vehicle holds, then lands (Ctrl-C again to abort)",
              file=sys.stderr)
        stop.set()
        loop.remove_signal_handler(signal.SIGINT)

    for sig in (signal.SIGINT, signal.SIGTERM):
        loop.add_signal_handler(sig, first)
    try:
        yield stop
    finally:
        for sig in (signal.SIGINT, signal.SIGTERM):
            loop.remove_signal_handler(sig)


def run(args: argparse.Namespace) -> int:
    from gcs.commands.sim import print_summary
    from gcs.mission import load_mission
    from gcs.settings import load_settings

    settings = load_settings(args.config)
    mission_path = args.mission or settings.mission
    if mission_path is None:
        raise ConfigError(f"{args.config}: no mission: give --mission or set gcs.mission")
    if not Path(mission_path).is_file():
        raise FileNotFoundError(f"{mission_path}: no such mission file")
    mission = load_mission(mission_path)
    log_path = args.log or run_log_path(settings.log_dir, mission.name, "run")
    summary, stopped = asyncio.run(_run(settings, mission, log_path, args.quiet))
    if args.log is None and log_path.exists():
        link_latest(log_path, mission.name, "run")
    print(f"drca-gcs: log {log_path}, raw MAVLink {log_path.with_suffix('.tlog')}",
          file=sys.stderr)
    print_summary(summary, as_json=args.json)
    if stopped:
        return EXIT_INTERRUPTED
    return EXIT_OK if summary["completed"] and summary["collisions"] == 0 else EXIT_RUN_FAILED


async def _run(settings: Settings, mission: Mission, log_path: Path, quiet: bool
               ) -> tuple[dict[str, Any], bool]:
    from gcs.app import run_daemon
    from gcs.commands.progress import enabled, watch_flight

    async with stop_on_signals() as stop, watch_flight(enabled(quiet)) as on_loop:
        summary = await run_daemon(settings, mission, log_path=log_path, stop=stop,
                                   on_loop=on_loop)
        return summary, stop.is_set()
