"""Zenoh flags shared by ``dashboard`` and ``watch`` (both only listen; docs/telemetry.md)."""

from __future__ import annotations

import argparse
import re

from gcs.errors import GcsError
from gcs.settings import ZenohSettings

#: Zenoh locators: PROTOCOL/ADDRESS[?metadata][#config]; IP protocols need HOST:PORT.
_IP_PROTOCOLS = ("tcp", "udp", "tls", "quic", "ws")
_OTHER_PROTOCOLS = ("unixsock-stream", "unixpipe", "serial", "vsock")
_HOST_PORT = re.compile(r"^(\[[0-9a-fA-F:]+\]|[A-Za-z0-9_.-]+):(\d{1,5})$")


def check_endpoint(endpoint: str) -> str:
    """A Zenoh endpoint, or a one-line GcsError saying what it should look like."""
    proto, sep, rest = endpoint.partition("/")
    address = re.split(r"[?#]", rest, maxsplit=1)[0]
    hint = "expected PROTOCOL/HOST:PORT, e.g. tcp/127.0.0.1:7447"
    if not sep or proto not in (*_IP_PROTOCOLS, *_OTHER_PROTOCOLS):
        raise GcsError(f"--zenoh-connect {endpoint}: {hint} "
                       f"(protocols: {', '.join(_IP_PROTOCOLS + _OTHER_PROTOCOLS)})")
    if proto in _IP_PROTOCOLS:
        match = _HOST_PORT.match(address)
        if match is None or not 0 < int(match.group(2)) < 65536:
            raise GcsError(f"--zenoh-connect {endpoint}: {hint}")
    return endpoint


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
                         connect=tuple(check_endpoint(e) for e in args.zenoh_connect),
                         multicast_scouting=not args.no_multicast)
