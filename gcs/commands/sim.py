"""``drca-gcs sim MISSION [--lockstep] [--json]``: fly a mission in simulation."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from gcs.commands.common import EXIT_OK, EXIT_RUN_FAILED, add_param_flag, load_checked
from gcs.errors import GcsError


def add_parser(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser("sim", help="fly a mission in simulation")
    parser.add_argument("mission", type=Path)
    parser.add_argument("--lockstep", action="store_true",
                        help="deterministic, faster than real time, no network")
    parser.add_argument("--json", action="store_true", help="print one JSON summary object")
    parser.add_argument("--log-dir", type=Path, default=Path("logs"),
                        help="directory of the flight log (default: logs/)")
    parser.add_argument("--log", type=Path, help="flight log path (overrides --log-dir)")
    parser.add_argument("--path", choices=("velocity", "acceleration"), default="velocity",
                        help="command path (default: Boeing additive velocity)")
    parser.add_argument("--method", choices=("drca", "orca", "none"), default=None,
                        help="avoidance method (default drca; orca: RVO2 via pyrvo)")
    parser.add_argument("--no-drca", action="store_true",
                        help="fly with no avoidance at all (same as --method none)")
    add_param_flag(parser)
    parser.add_argument("--command-delay-s", type=float, default=0.0,
                        help="delay every horizontal setpoint by this long (delay study)")
    parser.add_argument("--max-duration-s", type=float, default=600.0)
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from gcs.sim.lockstep import SimOptions, run_lockstep

    mission, params = load_checked(args.mission, args.param)
    if not args.lockstep:
        return _run_networked(args, mission)
    if args.command_delay_s < 0:
        raise GcsError(f"--command-delay-s must be >= 0, got {args.command_delay_s}")
    if args.no_drca and args.method not in (None, "none"):
        raise GcsError(f"--no-drca contradicts --method {args.method}")
    method = "none" if args.no_drca else (args.method or "drca")
    log_path = args.log or args.log_dir / f"{mission.name}.mcap"
    options = SimOptions(path=args.path, method=method,
                         command_delay_s=args.command_delay_s,
                         max_duration_s=args.max_duration_s)
    summary = run_lockstep(mission, params, options=options, log_path=log_path)
    print_summary(summary.to_json(), as_json=args.json)
    return EXIT_OK if summary.completed and summary.collisions == 0 else EXIT_RUN_FAILED


def _run_networked(args: argparse.Namespace, mission) -> int:
    """sitl-mock + mocap emulator + the daemon, in real time, over loopback UDP."""
    import asyncio

    from gcs.sim.networked import run_networked

    if args.method not in (None, "drca") or args.no_drca or args.command_delay_s:
        raise GcsError("sim: --method, --no-drca and --command-delay-s need --lockstep")
    log_path = args.log or args.log_dir / f"{mission.name}.mcap"
    summary = asyncio.run(run_networked(mission, log_path=log_path, overrides=dict(args.param),
                                        command_path=args.path))
    print_summary(summary, as_json=args.json)
    return EXIT_OK if summary["completed"] and summary["collisions"] == 0 else EXIT_RUN_FAILED


def print_summary(summary: dict[str, object], *, as_json: bool) -> None:
    """One JSON object, or aligned ``key value`` lines for people."""
    if as_json:
        print(json.dumps(summary))
        return
    for key, value in summary.items():
        print(f"{key:20s} {value}")
