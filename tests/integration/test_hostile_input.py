"""A flying daemon under attack (issue 10): the mission completes, the truth stays apart.

Two vehicles fly the thesis's head-on scenario through fuzzing proxies (tests/integration/
fuzz_proxy.py): about one datagram in three towards the daemon is hostile (random, truncated,
bit-flipped, NaN/inf/1e30 positions and velocities from the vehicle's own system id, DENIED acks
addressed to someone else), and the mocap feed carries frames stamped an hour ahead and bodies
at 1e30 m, and drops out in bursts so the daemon flies part of the time on the fuzzed telemetry.
Judged on sitl-mock's truth log, not on the daemon's belief.
"""

from __future__ import annotations

import asyncio
from pathlib import Path

import numpy as np
import pytest

from drca_common.truth_log import read_truth
from gcs.app import run_daemon
from gcs.checks import params_for_mission
from gcs.core.plausibility import Plausibility
from gcs.io.ports import free_udp_port
from gcs.log.flightlog import read_log
from gcs.mission import load_mission
from gcs.settings import MocapSettings, Settings, VehicleSettings
from gcs.sim.networked import sim_fleet, sitl_mock
from gcs.sim.truth import grade_truth
from tests.integration.fuzz_proxy import MavlinkFuzzProxy, MocapFuzzProxy
from tests.integration.sitl_net import FAST_READY
from tests.integration.zenoh_helpers import NO_ZENOH

pytestmark = [pytest.mark.integration, pytest.mark.asyncio, pytest.mark.timeout(180)]
MISSION = Path(__file__).resolve().parents[2] / "missions" / "scenario1_head_on.mission"


async def test_fuzzed_links_and_mocap_cost_samples_never_the_mission(tmp_path):
    mission = load_mission(MISSION)
    params = params_for_mission(mission)
    truth_path = tmp_path / "run.truth"
    mocap_listen = free_udp_port()
    async with MocapFuzzProxy(mocap_listen, seed=7) as mocap_proxy, \
            sitl_mock(MISSION, mocap_proxy.port,
                      [*FAST_READY, "--truth-log", str(truth_path)]) as ports:
        proxies = {s: await MavlinkFuzzProxy(p, s, seed=s).__aenter__()
                   for s, p in ports.items()}
        try:
            settings = Settings(
                vehicles=tuple(VehicleSettings(s, f"udpout:127.0.0.1:{proxies[s].port}")
                               for s in sorted(ports)),
                mocap=MocapSettings(listen=f"127.0.0.1:{mocap_listen}"), log_dir=tmp_path,
                fleet=sim_fleet(), zenoh=NO_ZENOH)
            summary = await asyncio.wait_for(
                run_daemon(settings, mission, log_path=tmp_path / "run.mcap"), 150)
        finally:
            for proxy in proxies.values():
                await proxy.__aexit__()
    sent = sum((p.sent for p in proxies.values()), mocap_proxy.sent)
    assert summary["completed"], (summary["failed"], summary["velocity_alarms"],
                                  summary["lost_vehicles"], summary["rejected"], sent)

    truth = grade_truth(read_truth(truth_path.read_bytes()), [1, 2], params.d_sep_m,
                        params.gamma_m)
    assert truth["true_collisions"] == 0 and truth["true_min_separation_m"] >= params.d_sep_m, \
        truth

    # what the attacker sent, and what the daemon counted
    for kind in ("random", "truncated", "bitflip", "absurd_position", "absurd_velocity",
                 "foreign_ack", "future", "absurd_position", "garbage", "dropped"):
        assert sent[kind] > 0, sent
    rejected = summary["rejected"]
    assert rejected["telemetry_samples"] > 0, rejected
    assert rejected["mocap_future_frames"] > 0 and rejected["mocap_implausible_bodies"] > 0, \
        rejected
    assert rejected["mocap_bad_datagrams"] > 0 and rejected["tick_errors"] == 0, rejected
    links = summary["link_stats"]
    for sys_id in ("1", "2"):     # the DENIED acks for another ground station: counted, ignored
        assert links["vehicles"][sys_id]["not_for_us"] > 0, links
    assert sum(e["bad_frames"] for e in links["endpoints"].values()) > 0, links

    # nothing non-finite or absurd left the daemon, nor entered its flight log
    for proxy in proxies.values():
        biggest, finite = proxy.max_setpoint()
        assert finite and biggest <= 2 * params.s_max_m_s, (proxy.sys_id, biggest)
    log = read_log(tmp_path / "run.mcap")
    seen = np.isin(log.labels["source"], ["mocap", "telemetry", "last_known"])
    pos, vel = log.fields["pos_ned_m"][seen], log.fields["vel_ned_m_s"][seen]
    gate = Plausibility()
    assert gate.sample_ok(pos, vel).all()
    assert (log.labels["source"] == "telemetry").any(), "the mocap bursts never took effect"
