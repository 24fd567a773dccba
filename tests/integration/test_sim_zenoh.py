"""``drca-gcs sim`` publishes on Zenoh with nothing configured (issue 11, acceptance).

The sim runs as a user runs it, as its own process; only its listen endpoint is moved to a port
chosen at run time (``--zenoh-listen``): the default, tcp/127.0.0.1:7447, is held by
tests/conftest.py so concurrent runs never meet there.
"""

from __future__ import annotations

import asyncio
import signal
import sys
from pathlib import Path

import numpy as np
import pytest

from gcs.io.ports import free_tcp_port
from gcs.io.zenoh_session import Keys
from gcs.settings import ZenohSettings
from tests.integration.zenoh_helpers import listener

pytestmark = [pytest.mark.integration, pytest.mark.asyncio, pytest.mark.timeout(90)]
SCENARIO4 = Path(__file__).resolve().parents[2] / "missions" / "scenario4_four_vehicle.mission"
KEYS = Keys(ZenohSettings().fleet)                  # the default fleet, "lab"
#: The documented rate of every vehicle/<id>/state key (docs/telemetry.md) [Hz].
DOCUMENTED_RATE_HZ = ZenohSettings().rate_hz
MEASURE_S = 4.0


async def _sim(*args: str) -> asyncio.subprocess.Process:
    return await asyncio.create_subprocess_exec(
        sys.executable, "-m", "gcs", "sim", *args, "--quiet",
        stdout=asyncio.subprocess.PIPE, stderr=asyncio.subprocess.PIPE)


def _rate_hz(arrivals: list[float]) -> float:
    t = np.asarray(arrivals)
    return (len(t) - 1) / (t[-1] - t[0])


# alone: a rate measured in real time. The publisher skips the cycles it is late for (it never
# catches up), so beside the parallel suite a starved sim measured 15.9 Hz of 20 (a clean-clone
# CI run, 2026-12-25), while alone it holds the rate.
@pytest.mark.alone
async def test_sim_publishes_all_four_vehicles_at_the_documented_rate(tmp_path):
    listen = f"tcp/127.0.0.1:{free_tcp_port()}"
    proc = await _sim(str(SCENARIO4), "--zenoh-listen", listen, "--log-dir", str(tmp_path))
    try:
        with listener("peer", connect=listen, fleet=KEYS.fleet) as (_session, rec):
            async with asyncio.timeout(40):           # sitl-mock boots, vehicles get ready
                while not all(rec.of(KEYS.state(i)) for i in (1, 2, 3, 4)):
                    await asyncio.sleep(0.1)
            start = asyncio.get_running_loop().time()
            await asyncio.sleep(MEASURE_S)
            window = {i: [t for t, _ in rec.of(KEYS.state(i))] for i in (1, 2, 3, 4)}
            last = {i: rec.of(KEYS.state(i))[-1][1] for i in (1, 2, 3, 4)}
            daemon_alive = rec.alive(KEYS.daemon_token)
    finally:
        if proc.returncode is None:
            proc.send_signal(signal.SIGINT)          # hold, land, exit 130
        _, err = await asyncio.wait_for(proc.communicate(), 45)
    assert proc.returncode == 130, err.decode()
    assert daemon_alive
    for i in (1, 2, 3, 4):
        arrivals = [t for t in window[i] if t >= start - 0.5]   # steady part only
        rate = _rate_hz(arrivals)
        print(f"vehicle {i}: {len(arrivals)} state samples, {rate:.2f} Hz")
        assert 0.85 * DOCUMENTED_RATE_HZ <= rate <= 1.05 * DOCUMENTED_RATE_HZ, (i, rate)
        assert last[i]["id"] == i and len(last[i]["pos_ned_m"]) == 3


async def test_sim_on_a_busy_zenoh_port_fails_with_one_line(tmp_path):
    import socket

    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        port = busy.getsockname()[1]
        proc = await _sim(str(SCENARIO4), "--zenoh-listen", f"tcp/127.0.0.1:{port}",
                          "--log-dir", str(tmp_path))
        _, err = await asyncio.wait_for(proc.communicate(), 45)
    errors = [line for line in err.decode().splitlines() if "error" in line]
    assert proc.returncode == 2
    assert errors == [f"drca-gcs: error: zenoh.listen: tcp/127.0.0.1:{port}: address already "
                      f"in use (another daemon or sim? set [zenoh] listen, or sim "
                      f"--zenoh-listen, elsewhere)"]
    assert "Traceback" not in err.decode()
