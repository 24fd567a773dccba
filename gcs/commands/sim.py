"""``drca-gcs sim MISSION [--lockstep] [--json]``: fly a mission in simulation.

Each run logs to a new file ``LOG_DIR/MISSION_MODE_UTC.mcap`` (MODE ``lockstep`` or
``networked``; the networked run's raw MAVLink beside it as ``.tlog``);
``LOG_DIR/MISSION_MODE.mcap`` is a symlink to the newest. ``--log FILE`` names the file
instead. Where the log went is printed on stderr (and is the summary's ``log``).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

from gcs.commands.common import (
    EXIT_INTERRUPTED,
    EXIT_OK,
    EXIT_RUN_FAILED,
    add_command,
    add_param_flag,
    link_latest,
    load_checked,
    run_log_path,
)
from gcs.commands.telemetry_args import add_publisher_flags, publisher_zenoh_from_args
from gcs.errors import ConfigError, GcsError
from gcs.settings import ShardSettings

if TYPE_CHECKING:
    from gcs.mission import Mission

EXAMPLES = """\
drca-gcs sim missions/scenario1_head_on.mission --lockstep --json
drca-gcs sim missions/scenario1_head_on.mission --lockstep --param eps=0.5 --method orca
drca-gcs sim missions/scenario4_four_vehicle.mission          # sitl-mock + daemon, real time
drca-gcs sim missions/scenario4_four_vehicle.mission --zenoh-listen tcp/0.0.0.0:7447  # LAN
drca-gcs sim missions/shard_west.mission --shard west --zenoh-listen tcp/127.0.0.1:7501 &
drca-gcs sim missions/shard_east.mission --shard east --zenoh-listen tcp/127.0.0.1:7502 \
    --zenoh-connect tcp/127.0.0.1:7501           # two shards avoiding each other's vehicles
"""


def add_parser(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    parser = add_command(sub, "sim", "fly a mission in simulation", EXAMPLES,
                         "Without --lockstep: sitl-mock vehicles and mocap, the real daemon, "
                         "over 127.0.0.1 UDP in real time; Ctrl-C holds, lands, exits 130.")
    parser.add_argument("mission", type=Path, help="mission file (docs/missions.md)")
    parser.add_argument("--lockstep", action="store_true",
                        help="deterministic, faster than real time, no network")
    parser.add_argument("--json", action="store_true", help="print one JSON summary object")
    parser.add_argument("--log-dir", type=Path, default=Path("logs"),
                        help="directory of the flight logs (default: logs/)")
    parser.add_argument("--log", type=Path, metavar="FILE",
                        help="flight log path (default: LOG_DIR/MISSION_MODE_UTC.mcap)")
    parser.add_argument("--path", choices=("velocity", "acceleration"), default="velocity",
                        help="command path (default: Boeing additive velocity)")
    parser.add_argument("--method", choices=("drca", "orca", "none"), default=None,
                        help="avoidance method (lockstep; default drca; orca: RVO2 via pyrvo)")
    parser.add_argument("--no-drca", action="store_true",
                        help="fly with no avoidance at all (same as --method none)")
    add_param_flag(parser)
    parser.add_argument("--command-delay-s", type=float, default=0.0, metavar="S",
                        help="lockstep: delay every horizontal setpoint by S seconds")
    parser.add_argument("--max-duration-s", type=float, default=600.0, metavar="S",
                        help="lockstep: stop the run after S simulated seconds (default 600)")
    parser.add_argument("--speedup", type=float, default=1.0, metavar="X",
                        help="networked: run the daemon's clock and sitl-mock X times real "
                             "time (0.5: slow motion, for more vehicles than the machine flies "
                             "in real time; benchmarks only, bench/shard_border.py)")
    add_publisher_flags(parser)
    shard = parser.add_argument_group("sharding (docs/sharding.md; networked only)")
    shard.add_argument("--shard", metavar="ID", help="this daemon is shard ID: it publishes its "
                       "vehicles' states and avoids the other shards' (on its Zenoh session)")
    shard.add_argument("--shard-fleet", metavar="NAME",
                       help="the key space the shards share, drca/NAME/shard/ (default: "
                            "--fleet; give each shard its own --fleet when vehicle ids repeat)")
    shard.add_argument("--shard-peer", action="append", default=[], metavar="ID",
                       help="avoid only these shards' vehicles (repeatable; default: every "
                            "shard of the fleet)")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    mission, params = load_checked(args.mission, args.param)
    if args.lockstep and (args.zenoh_listen or args.zenoh_connect or args.shard
                          or args.shard_peer or args.speedup != 1.0):
        raise GcsError("sim: --zenoh-listen, --zenoh-connect, --shard and --speedup need the "
                       "networked run (no --lockstep: it publishes nothing)")
    if not args.lockstep:
        return _run_networked(args, mission)
    from gcs.sim.lockstep import SimOptions, run_lockstep

    if args.command_delay_s < 0:
        raise GcsError(f"--command-delay-s must be >= 0, got {args.command_delay_s:g}")
    if not args.max_duration_s > 0:
        raise GcsError(f"--max-duration-s must be > 0, got {args.max_duration_s:g}")
    if args.no_drca and args.method not in (None, "none"):
        raise GcsError(f"--no-drca contradicts --method {args.method}")
    method = "none" if args.no_drca else (args.method or "drca")
    log_path = args.log or run_log_path(args.log_dir, mission.name, "lockstep")
    options = SimOptions(path=args.path, method=method,
                         command_delay_s=args.command_delay_s,
                         max_duration_s=args.max_duration_s)
    try:
        summary = run_lockstep(mission, params, options=options, log_path=log_path)
    finally:
        _report_log(args, log_path, mission.name, "lockstep")
    print_summary(summary.to_json(), as_json=args.json)
    return EXIT_OK if summary.completed and summary.collisions == 0 else EXIT_RUN_FAILED


def _run_networked(args: argparse.Namespace, mission: Mission) -> int:
    """sitl-mock + mocap emulator + the daemon, in real time, over loopback UDP."""
    import asyncio
    import functools

    from gcs.clock import ScaledTimeLoop
    from gcs.commands.progress import enabled, watch_flight
    from gcs.commands.run import stop_on_signals
    from gcs.sim.networked import run_networked

    if args.method not in (None, "drca") or args.no_drca or args.command_delay_s:
        raise GcsError("sim: --method, --no-drca and --command-delay-s need --lockstep")
    zenoh = publisher_zenoh_from_args(args)
    shard = _shard_from_args(args, zenoh.enabled)
    if not (0.1 <= args.speedup <= 100):
        raise GcsError(f"--speedup: must be in [0.1, 100], got {args.speedup:g}")
    sitl_args = [] if args.speedup == 1.0 else ["--speedup", f"{args.speedup:g}"]
    log_path = args.log or run_log_path(args.log_dir, mission.name, "networked")

    async def fly() -> tuple[dict[str, Any], bool]:
        async with stop_on_signals() as stop, watch_flight(enabled(args.quiet)) as on_loop:
            summary = await run_networked(mission, log_path=log_path,
                                          overrides=dict(args.param), command_path=args.path,
                                          zenoh=zenoh, stop=stop, on_loop=on_loop,
                                          shard=shard, sitl_args=sitl_args)
            return summary, stop.is_set()

    loop_factory = None if args.speedup == 1.0 else functools.partial(ScaledTimeLoop,
                                                                      args.speedup)
    try:
        with asyncio.Runner(loop_factory=loop_factory) as runner:
            summary, stopped = runner.run(fly())
    finally:
        if log_path.exists():
            _report_log(args, log_path, mission.name, "networked")
    print_summary(summary, as_json=args.json)
    if stopped:
        return EXIT_INTERRUPTED
    return EXIT_OK if summary["completed"] and summary["collisions"] == 0 else EXIT_RUN_FAILED


def _shard_from_args(args: argparse.Namespace, zenoh_enabled: bool) -> ShardSettings:
    """--shard / --shard-peer as ShardSettings; a broken rule names the flag."""
    if (args.shard_peer or args.shard_fleet) and args.shard is None:
        raise GcsError("--shard-peer and --shard-fleet need --shard")
    if args.shard is not None and not zenoh_enabled:
        raise GcsError("--shard: a shard talks to the others on Zenoh: drop --no-zenoh")
    try:
        return ShardSettings(id=args.shard, peers=tuple(args.shard_peer),
                             fleet=args.shard_fleet)
    except ConfigError as exc:
        flag = {"shard.peers": "--shard-peer", "shard.fleet": "--shard-fleet"}.get(
            str(exc).partition("[")[0].partition(":")[0], "--shard")
        raise GcsError(f"{flag}: {str(exc).partition(': ')[2]}") from exc


def _report_log(args: argparse.Namespace, log_path: Path, mission: str, mode: str) -> None:
    """Say on stderr where the log went (and, by default, point MISSION_MODE.mcap at it)."""
    if not log_path.exists():
        return
    extra = ""
    if args.log is None:
        extra = f" (newest {mode} run: {link_latest(log_path, mission, mode)})"
    tlog = log_path.with_suffix(".tlog")
    extra += f", raw MAVLink {tlog}" if tlog.exists() else ""
    print(f"drca-gcs: log {log_path}{extra}", file=sys.stderr)


def print_summary(summary: dict[str, object], *, as_json: bool) -> None:
    """One JSON object, or aligned ``key value`` lines for people."""
    if as_json:
        print(json.dumps(summary))
        return
    for key, value in summary.items():
        print(f"{key:20s} {value}")
