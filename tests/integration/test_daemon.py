"""The daemon against sitl-mock over real loopback UDP: scenarios, faults, start failures.

What only tests the daemon's logic runs in virtual time on in-memory links instead
(tests/virtual/test_daemon_virtual.py: link loss and rejoin, a refused arming, a frozen loop,
stale mocap, the velocity monitor, the mission's timing); what stays here needs real sockets,
processes or signals, or measures the networked path against the lockstep one.
"""

from __future__ import annotations

import asyncio
import sys
from pathlib import Path

import numpy as np
import pytest

from gcs.app import MissionStartError, run_daemon
from gcs.checks import params_for_mission
from gcs.control.summary import SUMMARY_KEYS
from gcs.io.ports import free_udp_port
from gcs.log.flightlog import read_log
from gcs.mission import load_mission
from gcs.settings import DAEMON_DRCA, FleetSettings, MocapSettings, Settings, VehicleSettings
from gcs.sim.lockstep import run_lockstep
from gcs.sim.networked import run_networked, sitl_mock
from tests.integration.sitl_net import FAST_READY
from tests.integration.zenoh_helpers import NO_ZENOH

pytestmark = [pytest.mark.integration, pytest.mark.asyncio, pytest.mark.timeout(180)]
MISSIONS = Path(__file__).resolve().parents[2] / "missions"
#: Documented tolerance of a networked trajectory against the lockstep one (docs/daemon.md) [m]:
#: against sitl-mock's realistic PX4 (its measured velocity response, t63 ≈ 1 s, against the
#: lockstep quadrotor's 0.3 s; measured 0.70-1.19 m), and against --ideal (measured 0.05 m).
PATH_TOLERANCE_M = {"realistic": 1.5, "ideal": 0.5}
#: gcs.realtime_priority of the daemons flown here: SCHED_FIFO for the loop thread (docs/daemon.md
#: "Real-time scheduling"), so the loop keeps its deadline while other tests (make test runs 4
#: at once) and other jobs load the 2 cores. Measured on scenario 1 --ideal at load average 10:
#: 376 overruns in 596 ticks on the default scheduler, 1 in 961 with SCHED_FIFO 10.
REALTIME_PRIORITY = 10


def _hausdorff_m(a: np.ndarray, b: np.ndarray) -> float:
    d = np.linalg.norm(a[:, None] - b[None], axis=2)
    return float(max(d.min(axis=1).max(), d.min(axis=0).max()))


def _airborne_path(log, i: int) -> np.ndarray:
    return log.fields["pos_ned_m"][:, i, :2][log.fields["present"][:, i] > 0.5]


@pytest.mark.xdist_group("thesis_scenarios_networked")   # not beside the virtual-time parity runs
@pytest.mark.parametrize(("name", "mock"), [
    ("scenario1_head_on", "realistic"), ("scenario2_hover_in_path", "realistic"),
    ("scenario3_static_obstacle", "realistic"), ("scenario4_four_vehicle", "realistic"),
    ("scenario1_head_on", "ideal")])
async def test_networked_scenario_matches_lockstep(name, mock, tmp_path):
    mission = load_mission(MISSIONS / f"{name}.mission")
    summary = await run_networked(mission, log_path=tmp_path / "net.mcap",
                                  sitl_args=["--ideal"] if mock == "ideal" else [],
                                  fleet=FleetSettings() if mock == "ideal" else None,
                                  zenoh=NO_ZENOH,
                                  realtime_priority=REALTIME_PRIORITY)
    assert summary["completed"], summary
    assert summary["collisions"] == 0, summary
    assert list(summary) == list(SUMMARY_KEYS)             # the lockstep's keys (graded on truth)
    assert summary["belief_agrees_with_truth"] and summary["true_collisions"] == 0, summary
    # The loop keeps its deadline: a test shares 2 cores with three other pytest-xdist workers
    # (a fresh CI clone also compiles every module on first import), so allow 5 % skipped ticks
    # here (1 % failed once under make test); a loop that misses more is broken. The
    # strict no-overrun target is bench/loop_latency.py's, on a quiet machine.
    assert summary["overruns"] <= 0.05 * summary["ticks"], \
        f"{summary['overruns']} overruns in {summary['ticks']} ticks, max tick " \
        f"{summary['max_tick_ms']} ms, jitter p99 {summary.get('jitter_p99_ms')} ms"
    lock = run_lockstep(mission, params_for_mission(mission), log_path=tmp_path / "lock.mcap")
    net_log, lock_log = read_log(tmp_path / "net.mcap"), read_log(tmp_path / "lock.mcap")
    assert set(net_log.labels["source"][-1]) == {"mocap"}, net_log.labels["source"][-1]
    for i in range(len(mission.vehicles)):
        dev = _hausdorff_m(_airborne_path(net_log, i), _airborne_path(lock_log, i))
        assert dev < PATH_TOLERANCE_M[mock], f"vehicle {i + 1}: {dev:.3f} m from lockstep"
    assert lock.completed, lock


# alone: the starved simulator answers late (three copies side by side took 2 of 9 below d_sep
# before the approach rate). One at a time with DAEMON_DRCA's barrier_approach_s: 1.32-1.53 m
# in 6 runs; without it 0.96-1.35 m, 2 of 9 below d_sep (docs/drca.md, "The approach rate")
@pytest.mark.alone
@pytest.mark.parametrize("name", ["scenario2_hover_in_path"])   # the one that collided
async def test_the_daemons_default_barrier_keeps_d_sep_through_the_real_pipeline(name, tmp_path):
    """The DRCA a config without a maneuver flies (gcs.settings.DAEMON_DRCA), on the realistic
    PX4. Scenario 2 (a vehicle hovering in the path) collided this way with the barrier's
    lockstep defaults (true minimum 0.02 m); with its brake, lag, velocity-loop time
    constant and approach rate set from PX4's measured response it must not."""
    mission = load_mission(MISSIONS / f"{name}.mission")
    summary = await run_networked(mission, log_path=tmp_path / "net.mcap", overrides=DAEMON_DRCA,
                                  zenoh=NO_ZENOH, realtime_priority=REALTIME_PRIORITY)
    d_sep_m = params_for_mission(mission, DAEMON_DRCA).d_sep_m
    seen = {k: summary[k] for k in ("completed", "failed", "collisions", "true_collisions",
                                    "min_separation_m", "true_min_separation_m", "overruns",
                                    "ticks", "duration_s")}
    assert summary["completed"] and summary["true_collisions"] == 0, seen
    assert summary["true_min_separation_m"] >= d_sep_m, seen
    assert summary["belief_agrees_with_truth"], seen


async def test_a_landed_vehicle_takes_off_again_on_the_realistic_px4(tmp_path):
    """Land, disarm, take off again (touch and go). PX4 ACKs the disarm before its heartbeat
    says so: the second takeoff must still arm (it skipped arming on the stale flag, and the
    heartbeat then failed the run with unexpected_disarm)."""
    path = tmp_path / "again.mission"
    path.write_text("vehicle 1, start => (0, 0);\n" + "takeoff 1, alt => 1;\nland 1;\n" * 2)
    summary = await run_networked(load_mission(path), log_path=tmp_path / "net.mcap",
                                  sitl_args=FAST_READY, zenoh=NO_ZENOH)
    assert summary["completed"], summary["failed"]
    kinds = [e["kind"] for e in read_log(tmp_path / "net.mcap").events]
    assert kinds.count("disarmed_after_landing") == 2 and kinds.count("armed") == 2, kinds


async def test_absent_vehicle_fails_start_with_one_line_and_nothing_flies(tmp_path):
    config = tmp_path / "c.toml"
    mission = tmp_path / "m.mission"
    mission.write_text("vehicle 1, start => (0, 0);\ntakeoff 1, alt => 1;\nland 1;\n")
    port = free_udp_port()
    config.write_text(f'[gcs]\nconnect_timeout_s = 1.5\nlog_dir = "{tmp_path}"\n'
                      f'[mocap]\nsource = "none"\n[zenoh]\nenabled = false\n'
                      f'[[vehicle]]\nsystem_id = 1\nendpoint = "udpout:127.0.0.1:{port}"\n')
    proc = await asyncio.create_subprocess_exec(
        sys.executable, "-m", "gcs", "run", "--config", str(config), "--mission", str(mission),
        stdout=asyncio.subprocess.PIPE, stderr=asyncio.subprocess.PIPE)
    out, err_bytes = await proc.communicate()
    err = err_bytes.decode().strip().splitlines()
    assert proc.returncode == 2 and len(err) == 1, err
    assert out == b""
    assert "vehicle 1: no heartbeat" in err[0] and str(port) in err[0]


async def test_sigint_holds_then_lands_and_closes_the_log(tmp_path):
    import json
    import signal

    mission_path = MISSIONS / "scenario1_head_on.mission"
    mocap_port = free_udp_port()
    async with sitl_mock(mission_path, mocap_port) as ports:
        config = tmp_path / "c.toml"
        vehicles = "".join(f'[[vehicle]]\nsystem_id = {s}\nendpoint = "udpout:127.0.0.1:{p}"\n'
                           for s, p in sorted(ports.items()))
        config.write_text(f'[gcs]\nlog_dir = "{tmp_path}"\n[mocap]\n'
                          f'listen = "127.0.0.1:{mocap_port}"\n[zenoh]\nenabled = false\n'
                          f'{vehicles}')
        proc = await asyncio.create_subprocess_exec(
            sys.executable, "-m", "gcs", "run", "--config", str(config), "--mission",
            str(mission_path), "--json", stdout=asyncio.subprocess.PIPE,
            stderr=asyncio.subprocess.PIPE)
        await asyncio.sleep(17.0)   # ready (PX4: 5.4-7.5 s), airborne, flying toward each other
        proc.send_signal(signal.SIGINT)
        out, err = await asyncio.wait_for(proc.communicate(), 60)
    assert proc.returncode == 130, err.decode()      # interrupted, after hold and land
    summary = json.loads(out)
    assert summary["failed"] == "stopped by signal" and not summary["completed"]
    log = read_log(summary["log"])               # LOG_DIR/MISSION_run_UTC.mcap (docs/cli.md)
    assert not log.truncated                     # closed cleanly: footer written
    stop_t = next(e["t_s"] for e in log.events if e["kind"] == "stopped_by_signal")
    pos = log.fields["pos_ned_m"]
    speed = np.linalg.norm(log.fields["vel_ned_m_s"][..., :2], axis=2)
    at_stop = speed[log.t_s <= stop_t][-1]
    # the realistic PX4 brakes at ≈1.4 m/s² after 0.25 s dead time (t63 ≈ 1 s)
    end_of_hold = speed[(log.t_s > stop_t + 1.8) & (log.t_s < stop_t + 2.0)].max(axis=0)
    assert np.all(end_of_hold < 0.5 * at_stop), (at_stop, end_of_hold)   # braking to a hold
    assert np.all(-pos[-1, :, 2] < 0.1)          # both on the ground at the end
    assert -pos[log.t_s <= stop_t][-1, :, 2].min() > 0.5   # they were flying when stopped


SHORT = ("vehicle 1, start => (0, 0);\ntakeoff 1, alt => 1.0;\nhover 1, 1.0;\nland 1;\n")
KEY = "a5" * 32


async def _fly_signed(tmp_path, daemon_key):
    tmp_path.mkdir()
    path = tmp_path / "m.mission"
    path.write_text(SHORT)
    mocap_port = free_udp_port()
    async with sitl_mock(path, mocap_port, [*FAST_READY, "--signing-key", KEY]) as ports:
        settings = Settings(vehicles=(VehicleSettings(1, f"udpout:127.0.0.1:{ports[1]}"),),
                            mocap=MocapSettings(listen=f"127.0.0.1:{mocap_port}"),
                            log_dir=tmp_path, signing_key=daemon_key, connect_timeout_s=3.0,
                            zenoh=NO_ZENOH)
        return await run_daemon(settings, load_mission(path), log_path=tmp_path / "s.mcap")


async def test_signed_link_flies_and_unsigned_commands_are_refused(tmp_path):
    summary = await _fly_signed(tmp_path / "a", KEY)
    assert summary["completed"] and summary["collisions"] == 0
    # sitl-mock never answers a peer whose frames it refuses, so we never hear it either
    with pytest.raises(MissionStartError, match="vehicle 1: no heartbeat"):
        await _fly_signed(tmp_path / "b", None)


async def test_no_kernel_compiles_during_a_flight(tmp_path):
    """Every compiled kernel of the tick (DRCA, fusion, guidance, setpoints) runs in flight on
    the one signature its warm-up compiled: a first call with other array layouts or dtypes
    would compile inside a tick (seconds with an empty cache: PX4 then refused OFFBOARD for the
    setpoints that did not stream, on a fresh clone)."""
    from gcs.kernels import barrier_numba, fusion_numba, guidance_numba, setpoint_numba
    dispatchers = (barrier_numba._kernel, fusion_numba._fuse, guidance_numba._law,
                   setpoint_numba._encode_send)
    for kernel in (barrier_numba, fusion_numba, guidance_numba, setpoint_numba):
        kernel.warm_up()
    before = [list(d.signatures) for d in dispatchers]
    path = tmp_path / "two.mission"
    path.write_text("vehicle 1, start => (0, 0);\nvehicle 2, start => (3, 0);\n"
                    "takeoff 1, alt => 1;\ntakeoff 2, alt => 1;\nbarrier;\n"
                    "goto 1, (0, 2), speed => 1;\ngoto 2, (3, 2), speed => 1;\nbarrier;\n"
                    "land 1;\nland 2;\n")
    summary = await run_networked(load_mission(path), log_path=tmp_path / "net.mcap",
                                  overrides={**DAEMON_DRCA, "kernel": "numba"},
                                  sitl_args=FAST_READY, zenoh=NO_ZENOH)
    assert summary["completed"], summary["failed"]
    assert [list(d.signatures) for d in dispatchers] == before
