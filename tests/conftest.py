"""Suite-wide pytest hooks for running the tests in parallel (``make test`` uses pytest-xdist
with ``--dist loadgroup``; docs/testing.md).

* A module- or class-scoped fixture is built once per worker that runs a test needing it: a test
  module whose tests share one (the README run, the comparison flights) is kept on one worker
  here, so the expensive fixture runs once as it does in a serial run. Every other test is
  scheduled on its own.
* CPU-bound tests (lockstep flights, Hypothesis, the input fuzz) get a longer default timeout:
  pytest's 120 s is there to catch hangs, and these run 2-5 times slower than alone when make
  test's workers and other jobs share the 2 cores (theorem 2's property test: 193 s alone at
  load average 10). A timeout marked on the test or its module wins.

Session-wide guard: tests never use the default Zenoh endpoint (docs/telemetry.md).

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

SHARED_SCOPES = {"module", "class", "package"}
CPU_BOUND = ("tests/property/", "tests/scenarios/", "tests/unit/test_input_fuzz.py")
CPU_BOUND_TIMEOUT_S = 600


def _uses_shared_fixture(item: pytest.Item) -> bool:
    info = getattr(item, "_fixtureinfo", None)
    if info is None:
        return False
    return any(defs[-1].scope in SHARED_SCOPES for defs in info.name2fixturedefs.values())


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    for item in items:
        path = item.nodeid.split("::", 1)[0]
        if _uses_shared_fixture(item) and item.get_closest_marker("xdist_group") is None:
            item.add_marker(pytest.mark.xdist_group(path))
        if path.startswith(CPU_BOUND) and item.get_closest_marker("timeout") is None:
            item.add_marker(pytest.mark.timeout(CPU_BOUND_TIMEOUT_S))


@pytest.fixture(scope="session", autouse=True)
def default_zenoh_endpoint_is_taken() -> Iterator[None]:
    host, _, port = DEFAULT_ZENOH_ENDPOINT.removeprefix("tcp/").rpartition(":")
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        with contextlib.suppress(OSError):          # already held: by another run, or a daemon
            sock.bind((host, int(port)))
            sock.listen()
        yield
