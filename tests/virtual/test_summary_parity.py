"""Lockstep and networked runs of each thesis scenario: one summary schema, one event set.

The networked run is run_daemon whole against sitl_mock (realistic PX4, mocap) on in-memory
wires in virtual time; the lockstep run is run_lockstep. Both print every key of
gcs.control.summary.SUMMARY_KEYS, and log the controller's event kinds; the daemon adds only the
kinds that need a radio link (LINK_EVENT_KINDS).
"""

from __future__ import annotations

from pathlib import Path

import pytest

from gcs.app import run_daemon
from gcs.checks import params_for_mission
from gcs.control.summary import EVENT_KINDS, LINK_EVENT_KINDS, SUMMARY_KEYS
from gcs.io.ports import free_udp_port
from gcs.log.flightlog import read_log
from gcs.mission import load_mission
from gcs.sim.lockstep import run_lockstep
from tests.virtual.memory_sitl import daemon_settings, memory_fleet
from tests.virtual.virtual_loop import virtual_time

ROOT = Path(__file__).resolve().parents[2]
SCENARIOS = ("scenario1_head_on", "scenario2_hover_in_path", "scenario3_static_obstacle",
             "scenario4_four_vehicle", "touch_and_go")
FAST_START = ("--ekf-warmup-s", "1", "--tick-hz", "50")

pytestmark = [pytest.mark.timeout(120)]


@pytest.mark.xdist_group("thesis_scenarios_networked")   # CPU-bound: not beside the real-time ones
@pytest.mark.parametrize("name", SCENARIOS)
@virtual_time
async def test_lockstep_and_networked_runs_print_the_same_keys_and_log_the_same_kinds(
        tmp_path, name):
    path = ROOT / "missions" / f"{name}.mission"
    mission = load_mission(path)
    lockstep = run_lockstep(mission, params_for_mission(mission),
                            log_path=tmp_path / "lockstep.mcap").to_json()
    mocap_port = free_udp_port()
    async with memory_fleet(path, FAST_START, mocap_port) as (_, network, mission):
        networked = await run_daemon(daemon_settings(mission, tmp_path, mocap_port), mission,
                                     log_path=tmp_path / "networked.mcap",
                                     make_transport=network)
    assert list(lockstep) == list(networked) == list(SUMMARY_KEYS)
    assert lockstep["completed"] and networked["completed"], networked["failed"]
    assert lockstep["collisions"] == networked["collisions"] == 0
    assert lockstep["lost_vehicles"] is None and networked["lost_vehicles"] == []
    assert lockstep["true_collisions"] == 0 and lockstep["belief_agrees_with_truth"] is True
    assert networked["true_collisions"] is None          # run_daemon alone: no truth to grade
    assert lockstep["ticks"] > 0 and networked["ticks"] > 0
    l_kinds = {e["kind"] for e in read_log(lockstep["log"]).events}
    n_kinds = {e["kind"] for e in read_log(networked["log"]).events}
    assert l_kinds <= EVENT_KINDS and n_kinds <= EVENT_KINDS | LINK_EVENT_KINDS, n_kinds
    assert n_kinds - LINK_EVENT_KINDS == l_kinds, (l_kinds, n_kinds)
