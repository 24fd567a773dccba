"""Suite-wide pytest hooks for running the tests in parallel (``make test`` uses pytest-xdist
with ``--dist loadgroup``; docs/testing.md).

A module- or class-scoped fixture is built once per worker that runs a test needing it: a test
module whose tests share one (the README run, the comparison flights) is kept on one worker
here, so the expensive fixture runs once as it does in a serial run. Every other test is
scheduled on its own.
"""

from __future__ import annotations

import pytest

SHARED_SCOPES = {"module", "class", "package"}


def _uses_shared_fixture(item: pytest.Item) -> bool:
    info = getattr(item, "_fixtureinfo", None)
    if info is None:
        return False
    return any(defs[-1].scope in SHARED_SCOPES for defs in info.name2fixturedefs.values())


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    for item in items:
        if _uses_shared_fixture(item) and item.get_closest_marker("xdist_group") is None:
            item.add_marker(pytest.mark.xdist_group(item.nodeid.split("::", 1)[0]))
