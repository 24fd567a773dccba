"""A bench killed with SIGTERM stops the processes it started (bench.report)."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
BENCH = """
import asyncio, sys
from bench.report import stop_children_on_sigterm
from gcs.procs import terminate

async def main():
    child = await asyncio.create_subprocess_exec(sys.executable, "-c",
                                                 "import time; time.sleep(60)")
    try:
        print(child.pid, flush=True)
        await asyncio.sleep(60)
    finally:
        await terminate(child)

if sys.argv[1] == "on":
    stop_children_on_sigterm()
asyncio.run(main())
"""


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    return True


@pytest.mark.parametrize("handler", ["on", "off"])
def test_sigterm_reaches_the_bench_children_only_with_the_handler(handler):
    with subprocess.Popen([sys.executable, "-c", BENCH, handler], cwd=ROOT, text=True,
                          stdout=subprocess.PIPE,
                          env={**os.environ, "PYTHONPATH": str(ROOT)}) as bench:
        child = int(bench.stdout.readline())
        try:
            bench.send_signal(signal.SIGTERM)
            bench.wait(timeout=10)
            deadline = time.monotonic() + 5
            while _alive(child) and time.monotonic() < deadline:
                time.sleep(0.05)
            assert _alive(child) == (handler == "off")
        finally:
            if _alive(child):
                os.kill(child, signal.SIGKILL)
