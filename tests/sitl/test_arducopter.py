"""Real ArduCopter SITL, cold-started, flown by ``python -m gcs run --config`` (make test-sitl).

The truth is the simulator's own state (SIM_STATE on each instance's second serial port, read by
the test), never the daemon's telemetry or its fleet frame.
"""

from __future__ import annotations

import json
import re
import time

import pytest

from gcs.io.ports import free_tcp_port, free_udp_port
from gcs.mission import load_mission
from tests.sitl.ardupilot import REPO, arducopters
from tests.sitl.head_on import check_head_on, fleet_config, homes_at_starts, run_daemon

pytestmark = [pytest.mark.sitl, pytest.mark.timeout(600)]
FLEET_ORIGIN = (-35.363261, 149.165230, 584.0)
SCENARIO1 = REPO / "missions/scenario1_head_on.mission"


def test_scenario1_two_arducopters_at_separate_homes_pass_left_and_land(tmp_path):
    mission = load_mission(SCENARIO1)
    with arducopters(homes_at_starts(mission, FLEET_ORIGIN), tmp_path) as aps:
        for ap in aps:
            ap.real_time()
        config = fleet_config(tmp_path, [f"udpin:127.0.0.1:{ap.gcs_port}" for ap in aps],
                              FLEET_ORIGIN)
        result = run_daemon(config, SCENARIO1, timeout_s=180)
        time.sleep(2.0)                      # the last heartbeats (disarmed) reach the test
        truths = [ap.link.truth for ap in aps]
    print(check_head_on(result, mission, truths, FLEET_ORIGIN, min_alt_m=0.8,
                        save_to=tmp_path / "truth.npz"))


def test_vehicles_booted_5_m_from_their_starts_are_refused_before_arming(tmp_path):
    mission = load_mission(SCENARIO1)
    with arducopters(homes_at_starts(mission, FLEET_ORIGIN, (0.0, 5.0)), tmp_path) as aps:
        config = fleet_config(tmp_path, [f"udpin:127.0.0.1:{ap.gcs_port}" for ap in aps],
                              FLEET_ORIGIN)
        result = run_daemon(config, SCENARIO1, timeout_s=200)
        truths = [ap.link.truth for ap in aps]
    assert result.returncode == 2, (result.returncode, result.stderr[-2000:])
    last = result.stderr.strip().splitlines()[-1]
    found = re.search(r"vehicle 1 is at \(north (\S+), east (\S+)\) m in the fleet frame, "
                      r"(\S+) m from its mission start \(north -5.00, east -5.00\)", last)
    assert found, last
    north, east, dist = (float(x) for x in found.groups())
    assert abs(north + 5.0) < 0.3 and abs(east) < 0.3 and abs(dist - 5.0) < 0.3, last
    assert not any(t.ever_armed for t in truths), [t.armed_t_s for t in truths]


def test_one_vehicle_on_tcp_and_one_on_a_shared_udpin_port(tmp_path):
    """Vehicle 1 on SITL's own TCP server (``tcp:``, the SITL default), vehicle 2 on a udpin
    port that vehicle 1 also sends to (its serial2): frames are routed by system id, vehicle 1's
    copies on the shared port are counted as unrouted, and the mission flies as before."""
    mission = load_mission(SCENARIO1)
    tcp_port, shared_port = free_tcp_port(), free_udp_port()
    ports = [["--serial0", f"tcp:{tcp_port}",
              "--serial2", f"udpclient:127.0.0.1:{shared_port}"],
             ["--serial0", f"udpclient:127.0.0.1:{shared_port}"]]
    with arducopters(homes_at_starts(mission, FLEET_ORIGIN), tmp_path, ports=ports) as aps:
        for ap in aps:
            ap.real_time()
        config = fleet_config(tmp_path, [f"tcp:127.0.0.1:{tcp_port}",
                                         f"udpin:127.0.0.1:{shared_port}"], FLEET_ORIGIN)
        result = run_daemon(config, SCENARIO1, timeout_s=180)
        time.sleep(2.0)
        truths = [ap.link.truth for ap in aps]
    print(check_head_on(result, mission, truths, FLEET_ORIGIN, min_alt_m=0.8,
                        save_to=tmp_path / "truth.npz"))
    endpoints = json.loads(result.stdout)["link_stats"]["endpoints"]
    shared = endpoints[f"udpin:127.0.0.1:{shared_port}"]
    # vehicle 1's serial2 carries its heartbeats (1 Hz; no stream was asked for there)
    assert shared["vehicles"] == [2] and shared["unrouted"] > 20, shared
    assert endpoints[f"tcp:127.0.0.1:{tcp_port}"]["connects"] >= 1
