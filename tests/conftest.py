"""Session-wide guard: tests never use the default Zenoh endpoint (docs/telemetry.md).

With no ``[zenoh]`` table the daemon and ``drca-gcs sim`` listen on tcp/127.0.0.1:7447. Two test
runs (or xdist workers, or a user's ``make demo``) on one machine would collide there, so every
test passes its own run-time endpoints or ``enabled = false``. This fixture holds 7447 for the
session: a test that forgets fails at once with "address already in use" instead of silently
talking to another run. (If something else holds 7447 already, that has the same effect.)
"""

from __future__ import annotations

import contextlib
import socket
from collections.abc import Iterator

import pytest

from gcs.settings import DEFAULT_ZENOH_ENDPOINT


@pytest.fixture(scope="session", autouse=True)
def default_zenoh_endpoint_is_taken() -> Iterator[None]:
    host, _, port = DEFAULT_ZENOH_ENDPOINT.removeprefix("tcp/").rpartition(":")
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        with contextlib.suppress(OSError):          # already held: by another run, or a daemon
            sock.bind((host, int(port)))
            sock.listen()
        yield
