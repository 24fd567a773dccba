"""``drca-gcs serve --config FILE``: the long-running fleet service (docs/daemon.md).

It connects to the configured vehicles as they appear and takes missions and operator commands
over Zenoh (``drca-gcs fly``, ``hold``, ``land``, ...). SIGINT/SIGTERM: every run ends, every
airborne vehicle lands, then it exits 0 (130 on a second Ctrl-C).
"""

from __future__ import annotations

import argparse
import asyncio
import functools
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

from gcs.clock import ScaledTimeLoop
from gcs.commands.common import EXIT_OK, add_command, run_log_path
from gcs.errors import ConfigError

if TYPE_CHECKING:
    from gcs.settings import Settings

EXAMPLES = """\
drca-gcs serve --config config/lab.toml -v
drca-gcs fly missions/scenario1_head_on.mission --config config/lab.toml   # from elsewhere
"""


def add_parser(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    parser = add_command(sub, "serve", "run the fleet service: missions and commands over Zenoh",
                         EXAMPLES, "Stays up; vehicles connect as they appear and rejoin "
                         "holding after a lost link; Ctrl-C lands every airborne vehicle.")
    parser.add_argument("--config", type=Path, required=True, help="TOML config (docs/config.md)")
    parser.add_argument("--log", type=Path, metavar="FILE",
                        help="service log path (default: LOG_DIR/serve_serve_UTC.mcap)")
    parser.add_argument("--speedup", type=float, default=1.0, metavar="X",
                        help="run the service's clock X times faster than real time, beside "
                             "sitl-mock --speedup X (soak benchmarks only; bench/soak.py)")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from gcs.io.zenoh_session import dumps
    from gcs.settings import load_settings

    settings = load_settings(args.config)
    if not (0.1 <= args.speedup <= 100):
        raise ConfigError(f"--speedup: must be in [0.1, 100], got {args.speedup:g}")
    log_path = args.log or run_log_path(settings.log_dir, "serve", "serve")
    loop_factory = None if args.speedup == 1.0 else functools.partial(ScaledTimeLoop,
                                                                      args.speedup)
    with asyncio.Runner(loop_factory=loop_factory) as runner:
        status = runner.run(_serve(settings, log_path))
    print(dumps({"log": str(log_path), "metrics": status["metrics"],
                      "runs": status["service"]["finished"]}), file=sys.stdout)
    return EXIT_OK


async def _serve(settings: Settings, log_path: Path) -> dict[str, Any]:
    from gcs.commands.run import stop_on_signals
    from gcs.service.app import run_service

    async with stop_on_signals() as stop:
        return await run_service(settings, log_path=log_path, stop=stop)
