"""The sitl-mock process: startup lines, telemetry pushed to --gcs, clean exit on signals."""

from __future__ import annotations

import signal
import subprocess
import sys

import pytest

from gcs.io.ports import free_udp_ports
from tests.integration import mavutil_client as mc
from tests.integration.sitl_net import LOCALHOST

pytestmark = [pytest.mark.integration, pytest.mark.timeout(30)]


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_cli_starts_pushes_and_stops_cleanly(sig):
    gcs = free_udp_ports(1)
    argv = [sys.executable, "-m", "sitl_mock", "--vehicles", "2", "--base-port", "0",
            "--gcs", f"{LOCALHOST}:{gcs}", "--gcs-mode", "shared", "--autopilot", "ardupilot"]
    with subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                          text=True) as proc:
        try:
            lines = [proc.stdout.readline() for _ in range(2)]
            assert [line.split()[:3] for line in lines] == [["sysid", "1", "ardupilot"],
                                                            ["sysid", "2", "ardupilot"]]
            assert all(f"gcs {LOCALHOST}:{gcs}" in line for line in lines)
            m = mc.connect(f"udpin:{LOCALHOST}:{gcs}")
            try:
                seen: set[int] = set()
                mc.pump(m, 2.5, until=lambda x: x.get_type() == "HEARTBEAT"
                        and (seen.add(x.get_srcSystem()) or seen == {1, 2}))
                assert seen == {1, 2}
            finally:
                m.close()
            proc.send_signal(sig)
            out, err = proc.communicate(timeout=10)
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.communicate()
    assert proc.returncode == 0, err
    assert "sitl-mock stopped" in out and "Traceback" not in err
