"""Zenoh flags shared by ``dashboard`` and ``watch`` (both only listen; docs/telemetry.md)."""

from __future__ import annotations

import argparse

from gcs.settings import ZenohSettings


def add_zenoh_flags(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--zenoh-connect", action="append", default=[], metavar="ENDPOINT",
                        help="Zenoh endpoint of a daemon or router, e.g. tcp/router:7447 "
                             "(repeatable; default: find peers by multicast scouting)")
    parser.add_argument("--zenoh-mode", choices=("peer", "client"), default="peer",
                        help="peer (default) or client (of the routers in --zenoh-connect)")
    parser.add_argument("--fleet", default="lab", help="key space drca/FLEET/ (default lab)")
    parser.add_argument("--no-multicast", action="store_true",
                        help="no multicast scouting: only the --zenoh-connect endpoints")


def zenoh_from_args(args: argparse.Namespace) -> ZenohSettings:
    """The listener's session settings (a ConfigError for a bad combination)."""
    return ZenohSettings(enabled=True, fleet=args.fleet, mode=args.zenoh_mode,
                         connect=tuple(args.zenoh_connect),
                         multicast_scouting=not args.no_multicast)
