"""Zenoh flags: the listeners' (``dashboard``, ``watch``) and the publisher's (``sim``).

Both default to the loopback endpoint of docs/telemetry.md (``tcp/127.0.0.1:7447``, no multicast):
``drca-gcs sim`` listens there and the dashboard connects there, with nothing to configure.
"""

from __future__ import annotations

import argparse
import re
from pathlib import Path

from gcs.auth_settings import ZenohAuthSettings
from gcs.errors import GcsError
from gcs.settings import DEFAULT_ZENOH_ENDPOINT, ZenohSettings

#: Zenoh locators: PROTOCOL/ADDRESS[?metadata][#config]; IP protocols need HOST:PORT.
_IP_PROTOCOLS = ("tcp", "udp", "tls", "quic", "ws")
_OTHER_PROTOCOLS = ("unixsock-stream", "unixpipe", "serial", "vsock")
_HOST_PORT = re.compile(r"^(\[[0-9a-fA-F:]+\]|[A-Za-z0-9_.-]+):(\d{1,5})$")


def check_endpoint(endpoint: str, flag: str = "--zenoh-connect") -> str:
    """A Zenoh endpoint, or a one-line GcsError saying what it should look like."""
    proto, sep, rest = endpoint.partition("/")
    address = re.split(r"[?#]", rest, maxsplit=1)[0]
    hint = "expected PROTOCOL/HOST:PORT, e.g. tcp/127.0.0.1:7447"
    if not sep or proto not in (*_IP_PROTOCOLS, *_OTHER_PROTOCOLS):
        raise GcsError(f"{flag} {endpoint}: {hint} "
                       f"(protocols: {', '.join(_IP_PROTOCOLS + _OTHER_PROTOCOLS)})")
    if proto in _IP_PROTOCOLS:
        match = _HOST_PORT.match(address)
        if match is None or not 0 < int(match.group(2)) < 65536:
            raise GcsError(f"{flag} {endpoint}: {hint}")
    return endpoint


def add_zenoh_flags(parser: argparse.ArgumentParser) -> None:
    """The listener's flags (``dashboard``, ``watch``)."""
    parser.add_argument("--zenoh-connect", action="append", default=[], metavar="ENDPOINT",
                        help="Zenoh endpoint of a daemon or router (repeatable; default "
                             f"{DEFAULT_ZENOH_ENDPOINT}, where the daemon and sim listen)")
    parser.add_argument("--zenoh-mode", choices=("peer", "client"), default="peer",
                        help="peer (default) or client (of the routers in --zenoh-connect)")
    parser.add_argument("--fleet", default="lab", help="key space drca/FLEET/ (default lab)")
    parser.add_argument("--zenoh-user", metavar="USER",
                        help="log in as USER to a service with [zenoh.auth] (docs/service.md)")
    parser.add_argument("--zenoh-password-file", type=Path, metavar="FILE",
                        help="file whose first line is --zenoh-user's password")
    scouting = parser.add_mutually_exclusive_group()
    scouting.add_argument("--multicast", action="store_true",
                          help="also find daemons on the LAN by multicast scouting")
    scouting.add_argument("--no-multicast", action="store_true",
                          help="no multicast scouting (the default): only --zenoh-connect")


def zenoh_from_args(args: argparse.Namespace) -> ZenohSettings:
    """The listener's session settings (a ConfigError for a bad combination). It never listens:
    the daemon holds the default endpoint."""
    connect = tuple(check_endpoint(e) for e in args.zenoh_connect) or (DEFAULT_ZENOH_ENDPOINT,)
    auth = ZenohAuthSettings(user=args.zenoh_user, password_file=args.zenoh_password_file)
    return ZenohSettings(enabled=True, fleet=args.fleet, mode=args.zenoh_mode, connect=connect,
                         listen=(), multicast_scouting=args.multicast, auth=auth)


def add_publisher_flags(parser: argparse.ArgumentParser) -> None:
    """The publisher's flags (``sim``): where its daemon's Zenoh session listens."""
    group = parser.add_argument_group("telemetry on Zenoh (docs/telemetry.md)")
    group.add_argument("--zenoh-listen", action="append", default=[], metavar="ENDPOINT",
                       help=f"listen here (repeatable; default {DEFAULT_ZENOH_ENDPOINT})")
    group.add_argument("--zenoh-connect", action="append", default=[], metavar="ENDPOINT",
                       help="also connect to this peer or router (repeatable)")
    group.add_argument("--fleet", default="lab", help="key space drca/FLEET/ (default lab)")
    group.add_argument("--no-zenoh", action="store_true", help="publish no telemetry")


def publisher_zenoh_from_args(args: argparse.Namespace) -> ZenohSettings:
    """The publisher's session: the defaults of ZenohSettings unless a flag says otherwise."""
    if args.no_zenoh and (args.zenoh_listen or args.zenoh_connect):
        raise GcsError("--no-zenoh contradicts --zenoh-listen / --zenoh-connect")
    listen = tuple(check_endpoint(e, "--zenoh-listen") for e in args.zenoh_listen)
    return ZenohSettings(enabled=not args.no_zenoh, fleet=args.fleet,
                         listen=listen or (DEFAULT_ZENOH_ENDPOINT,),
                         connect=tuple(check_endpoint(e) for e in args.zenoh_connect))
