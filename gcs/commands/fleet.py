"""Clients of the fleet service (``drca-gcs serve``), over Zenoh (docs/cli.md, docs/telemetry.md).

``fly MISSION`` submits and follows the run to its end (exit 0 completed, 1 failed, 2 refused);
``status`` prints the status JSON (exit 0 answered, 1 nobody within --timeout-s); ``abort RUN``,
``hold [V...]``, ``land [V...]`` (none: every vehicle), ``estop V... --yes`` (force disarm).
Every command prints the service's JSON reply on stdout; a refusal is also one line on stderr.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

from gcs.commands.common import EXIT_BAD_INPUT, EXIT_OK, EXIT_RUN_FAILED, add_command
from gcs.commands.telemetry_args import check_endpoint

if TYPE_CHECKING:
    from gcs.settings import ZenohSettings

#: fly: a service that has said nothing about the run for this long is asked for its status [s].
FLY_SILENCE_S = 5.0


def _client_flags(parser: argparse.ArgumentParser, timeout_s: float = 5.0) -> None:
    parser.add_argument("--config", type=Path, help="TOML config: its [zenoh] fleet and "
                        "endpoints (connect, else listen)")
    parser.add_argument("--zenoh-connect", action="append", default=[], metavar="ENDPOINT",
                        help="the service's Zenoh endpoint (default: from --config, else "
                             "tcp/127.0.0.1:7447)")
    parser.add_argument("--fleet", help="key space drca/FLEET/ (default: --config's, else lab)")
    parser.add_argument("--timeout-s", type=float, default=timeout_s,
                        help=f"wait this long for the service's reply (default {timeout_s:g})")


def add_parser(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = add_command(sub, "fly", "submit a mission to the fleet service and follow it",
                    "drca-gcs fly missions/scenario1_head_on.mission --config config/lab.toml",
                    "Exit 0 completed, 1 failed, 2 refused.")
    p.add_argument("mission", type=Path, help="mission file")
    _client_flags(p, timeout_s=30.0)
    p.set_defaults(func=fly)
    p = add_command(sub, "status", "print the fleet service's status JSON",
                    "drca-gcs status --zenoh-connect tcp/127.0.0.1:7447",
                    "Exit 0 if a service answered, 1 if none did within --timeout-s.")
    _client_flags(p)
    p.set_defaults(func=status)
    p = add_command(sub, "abort", "abort a run of the fleet service (its vehicles hold)",
                    "drca-gcs abort scenario1_head_on-1a2b3c")
    p.add_argument("run", help="run id (printed by fly, listed by status)")
    _client_flags(p)
    p.set_defaults(func=lambda a: _simple(a, "abort", {"run": a.run}))
    for name, what in (("hold", "hold their position"), ("land", "land where they are")):
        p = add_command(sub, name, f"vehicles {what} (none named: every vehicle)",
                        f"drca-gcs {name} 2 3\ndrca-gcs {name}")
        p.add_argument("vehicles", nargs="*", type=int, metavar="V", help="system ids")
        _client_flags(p)
        p.set_defaults(func=lambda a, n=name: _simple(a, n, {"vehicles": a.vehicles}))
    p = add_command(sub, "estop", "force-disarm vehicles now, in the air too",
                    "drca-gcs estop 2 --yes", "They fall: requires --yes.")
    p.add_argument("vehicles", nargs="+", type=int, metavar="V", help="system ids")
    p.add_argument("--yes", action="store_true", help="yes, disarm them in flight")
    _client_flags(p)
    p.set_defaults(func=estop)


def _settings(args: argparse.Namespace) -> ZenohSettings:
    from gcs.service.client import client_settings
    from gcs.settings import load_settings

    fleet, endpoints = "lab", tuple(check_endpoint(e) for e in args.zenoh_connect)
    base = None
    if args.config is not None:
        base = load_settings(args.config).zenoh
        fleet = base.fleet
        endpoints = endpoints or base.connect or base.listen
    return client_settings(args.fleet or fleet, endpoints, base)


def _print(reply: dict[str, Any]) -> None:
    print(json.dumps(reply), flush=True)


def _simple(args: argparse.Namespace, command: str, body: dict[str, Any]) -> int:
    async def go() -> int:
        from gcs.service.client import service_client

        async with service_client(_settings(args)) as client:
            reply = await client.request(command, body, args.timeout_s)
        _print(reply)
        if not reply.get("ok"):
            print(f"drca-gcs: {command} refused: {reply.get('error')}", file=sys.stderr)
            return EXIT_BAD_INPUT
        return EXIT_OK
    return asyncio.run(go())


def estop(args: argparse.Namespace) -> int:
    if not args.yes:
        print("drca-gcs: error: estop disarms in flight (the vehicles fall): add --yes",
              file=sys.stderr)
        return EXIT_BAD_INPUT
    return _simple(args, "estop", {"vehicles": args.vehicles})


def status(args: argparse.Namespace) -> int:
    async def go() -> int:
        from gcs.service.client import service_client

        async with service_client(_settings(args)) as client:
            reply = await client.status(args.timeout_s)
        if reply is None:
            print(f"drca-gcs: no service answered within {args.timeout_s:g} s", file=sys.stderr)
            return EXIT_RUN_FAILED
        _print(reply)
        return EXIT_OK
    return asyncio.run(go())


def fly(args: argparse.Namespace) -> int:
    text = args.mission.read_text(encoding="utf-8")
    return asyncio.run(_fly(args, {"mission": text, "path": args.mission.name}))


async def _fly(args: argparse.Namespace, body: dict[str, Any]) -> int:
    from gcs.service.client import NoService, service_client

    async with service_client(_settings(args)) as client, client.runs() as runs:
        reply = await client.request("fly", body, args.timeout_s)
        if not reply.get("ok"):
            _print(reply)
            print(f"drca-gcs: fly refused: {reply.get('error')}", file=sys.stderr)
            return EXIT_BAD_INPUT
        run_id = reply["run"]
        print(f"drca-gcs: run {run_id} accepted", file=sys.stderr, flush=True)
        try:
            return await _follow(client, runs, run_id, args.timeout_s)
        except NoService as exc:          # accepted, then lost: the outcome is not a success
            print(f"drca-gcs: error: {exc}", file=sys.stderr)
            return EXIT_RUN_FAILED


async def _follow(client: Any, runs: Any, run_id: str, timeout_s: float) -> int:
    """Until the run's final summary: print it; 0 completed without collision, else 1."""
    while True:
        try:
            async with asyncio.timeout(FLY_SILENCE_S):
                batch = await runs.batch()
        except TimeoutError:
            summary = await _finished_in_status(client, run_id, timeout_s)
            if summary is None:
                continue
            batch = [{"run": run_id, "state": "finished", "summary": summary}]
        for message in batch:
            if message.get("run") == run_id and message.get("state") == "finished":
                summary = message.get("summary") or {}
                _print(summary)
                ok = summary.get("completed") and summary.get("collisions") == 0
                return EXIT_OK if ok else EXIT_RUN_FAILED


async def _finished_in_status(client: Any, run_id: str, timeout_s: float
                              ) -> dict[str, Any] | None:
    """The run's summary from ``status`` if it finished (a missed put); NoService if nobody
    answers."""
    from gcs.service.client import NoService

    reply = await client.status(timeout_s)
    if reply is None:
        raise NoService(f"the service went silent while run {run_id} flew")
    service = reply.get("service") or {}
    for summary in service.get("finished", []):
        if summary.get("run") == run_id:
            return dict(summary)
    if run_id not in (service.get("runs") or {}):
        raise NoService(f"the service does not know run {run_id} (restarted?)")
    return None
