"""Telemetry on Zenoh from the real daemon against sitl-mock (docs/telemetry.md).

Every session here has multicast scouting off and explicit 127.0.0.1 endpoints on ports chosen
at run time, so concurrent test runs on one machine stay apart.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import signal
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import zenoh

from gcs.io.ports import free_udp_port
from gcs.io.zenoh_session import Keys
from gcs.log.flightlog import read_log
from gcs.mission import load_mission
from gcs.sim.networked import run_networked, sitl_mock
from tests.integration.sitl_net import FAST_READY
from tests.integration.zenoh_helpers import (
    FLEET,
    daemon_zenoh,
    endpoint,
    listener,
    query_status,
    session_config,
    write_daemon_config,
)

pytestmark = [pytest.mark.integration, pytest.mark.asyncio, pytest.mark.timeout(120)]
MISSIONS = Path(__file__).resolve().parents[2] / "missions"
HEAD_ON = MISSIONS / "scenario1_head_on.mission"
KEYS = Keys(FLEET)
RATE_HZ = 20.0
#: Accepted measured rate, as a fraction of the configured one (2 shared cores, other tests).
RATE_TOLERANCE = (0.85, 1.05)


async def _wait_for(predicate, timeout_s: float, what: str, period_s: float = 0.05) -> None:
    try:
        async with asyncio.timeout(timeout_s):
            while not predicate():
                await asyncio.sleep(period_s)
    except TimeoutError:
        raise AssertionError(f"timed out after {timeout_s} s waiting for {what}") from None


def _measured_rate_hz(arrivals: list[float]) -> float:
    """Samples per second over the steady part (first and last second dropped)."""
    t = np.array(arrivals)
    t = t[(t > t[0] + 1.0) & (t < t[-1] - 1.0)]
    return (len(t) - 1) / (t[-1] - t[0])


async def test_head_on_mission_publishes_state_events_status(tmp_path):
    mission = load_mission(HEAD_ON)
    listen_ep = endpoint()
    # the listener first, the daemon connecting to it: its subscription is there before the
    # daemon's first event (listening after the daemon came up, it missed events 1-2 once
    # on a loaded clean-clone CI)
    with listener("peer", listen=listen_ep) as (session, rec):
        settings = daemon_zenoh(connect=listen_ep, rate_hz=RATE_HZ)
        daemon = asyncio.create_task(run_networked(mission, log_path=tmp_path / "r.mcap",
                                                   zenoh=settings, sitl_args=FAST_READY))
        await _wait_for(lambda: rec.alive(KEYS.daemon_token), 15, "the daemon's token")
        await _wait_for(lambda: len(rec.of(KEYS.state(1))) > 40, 20, "state samples")
        statuses = await asyncio.to_thread(query_status, session)
        mid_flight = {1: rec.alive(KEYS.vehicle_token(1)), 2: rec.alive(KEYS.vehicle_token(2))}
        summary = await daemon
    assert summary["completed"], summary

    [status] = statuses
    assert status["fleet"] == FLEET and status["mission"]["name"] == "scenario1_head_on"
    assert [v["id"] for v in status["vehicles"]] == [1, 2]
    assert status["mission"]["vehicles"][0]["waypoints_ne_m"] == [[5.0, 5.0]]
    assert status["params"]["d_sep_m"] == pytest.approx(1.0)
    assert set(status["vehicles"][0]["state"]) >= {"pos_ned_m", "vel_ned_m_s", "source",
                                                   "age_s", "mode", "armed", "link", "alarm",
                                                   "autopilot_mode", "battery_voltage_v",
                                                   "battery_remaining_pct", "statustext"}
    assert mid_flight == {1: True, 2: True}

    for sys_id in (1, 2):
        state = rec.of(KEYS.state(sys_id))
        drca = rec.of(KEYS.drca(sys_id))
        rate = _measured_rate_hz([t for t, _ in state])
        assert RATE_TOLERANCE[0] * RATE_HZ <= rate <= RATE_TOLERANCE[1] * RATE_HZ, rate
        assert len(drca) >= 0.9 * len(state)
        assert state[-1][1]["id"] == sys_id and state[-1][1]["source"] == "mocap"
        flying = [p for _, p in state if p["armed"]]
        assert flying and all(p["autopilot_mode"] == "OFFBOARD" for p in flying[-10:])
        assert 0 < flying[-1]["battery_remaining_pct"] <= 100
        assert 10 < flying[-1]["battery_voltage_v"] < 30       # sitl-mock's 4S pack [V]
        assert set(drca[-1][1]) >= {"in_bound", "conflict", "mode", "p_plus", "p_minus",
                                    "u_d_ne_m_s2", "u_ne_m_s2", "dv_add_ned_m_s",
                                    "setpoint_vel_ned_m_s"}
        assert any(p["conflict"] for _, p in drca)      # the encounter, seen live
    events = [p for _, p in rec.of(KEYS.events)]
    kinds = [(e["kind"], e.get("vehicle")) for e in events]
    for sys_id in (1, 2):
        assert ("conflict_entered", sys_id) in kinds and ("conflict_left", sys_id) in kinds
    assert [e["seq"] for e in events] == list(range(1, len(events) + 1))
    app_only = {"mission_started", "run_finished", "stopped_by_signal", "start_failed",
                "vehicle_frame"}
    logged = [(e["kind"], e.get("vehicle")) for e in read_log(tmp_path / "r.mcap").events
              if e["kind"] not in app_only]
    assert kinds == logged                   # every loop event, in order, none lost


def _kill_config(tmp_path: Path, ports, mocap_port, settings) -> Path:
    return write_daemon_config(tmp_path / "daemon.toml", ports, mocap_port, tmp_path, settings)


async def _spawn_daemon(config: Path, mission: Path, log: Path) -> asyncio.subprocess.Process:
    return await asyncio.create_subprocess_exec(
        sys.executable, "-m", "gcs", "run", "--config", str(config), "--mission", str(mission),
        "--log", str(log), stdout=asyncio.subprocess.DEVNULL, stderr=asyncio.subprocess.PIPE)


async def test_sigkill_mid_flight_drops_the_token_and_keeps_the_log(tmp_path):
    daemon_ep = endpoint()
    mocap_port = free_udp_port()
    log_path = tmp_path / "killed.mcap"
    async with sitl_mock(HEAD_ON, mocap_port, FAST_READY) as ports:
        config = _kill_config(tmp_path, ports, mocap_port, daemon_zenoh(listen=daemon_ep))
        proc = await _spawn_daemon(config, HEAD_ON, log_path)
        try:
            await asyncio.sleep(1.0)
            with listener("peer", connect=daemon_ep) as (_session, rec):
                def flying() -> bool:
                    state = rec.of(KEYS.state(1))
                    return bool(state) and state[-1][1]["armed"] and \
                        -state[-1][1]["pos_ned_m"][2] > 0.5
                await _wait_for(flying, 60, "vehicle 1 airborne")
                assert rec.alive(KEYS.daemon_token)
                await asyncio.sleep(2.0)
                _, last = rec.of(KEYS.state(1))[-1]
                assert proc.returncode is None          # still flying when it is killed
                proc.send_signal(signal.SIGKILL)
                killed_unix_s = time.time()
                await _wait_for(lambda: rec.alive(KEYS.daemon_token) is False, 10,
                                "the daemon's token to go")
                assert rec.alive(KEYS.vehicle_token(1)) is False
        finally:
            if proc.returncode is None:
                proc.kill()
            await proc.wait()
    # no `returncode == -SIGKILL`: one CI run got 255 and asyncio's "Unknown child process
    # pid" (some other waitpid() in this worker had reaped it first; pid_max is 32768 here),
    # and the kill's effect is what is asserted: the token went, the log is kept
    # the log's writer process (gcs.log.background) outlives the daemon: it reads the end of
    # its pipe and closes the file, complete up to what the daemon had handed over
    deadline = time.monotonic() + 20
    while True:
        with contextlib.suppress(Exception):
            log = read_log(log_path)
            if not log.truncated:
                break
        assert time.monotonic() < deadline, "the orphaned log writer did not close the file"
        await asyncio.sleep(0.2)
    t_kill_s = last["t_s"] + (killed_unix_s - last["wall_time_unix_s"])   # daemon clock
    print(f"kill at t={t_kill_s:.3f} s, last logged tick t={log.t_s[-1]:.3f} s")
    assert t_kill_s - log.t_s[-1] <= 1.0, (t_kill_s, log.t_s[-1])
    assert log.fields["pos_ned_m"].shape[0] == len(log.t_s) > 100
    assert "drca" in log.meta["algorithms"] and log.meta["mission"]["text"]


async def test_router_topology_daemon_as_client(tmp_path):
    router_ep = endpoint()
    settings = daemon_zenoh(connect=router_ep, mode="client")
    stop = asyncio.Event()
    with zenoh.open(session_config("router", listen=router_ep)):
        with listener("client", connect=router_ep) as (_session, rec):
            daemon = asyncio.create_task(run_networked(
                load_mission(HEAD_ON), log_path=tmp_path / "r.mcap", zenoh=settings,
                stop=stop))
            try:
                await _wait_for(lambda: all(len(rec.of(KEYS.state(s))) > 20 for s in (1, 2)),
                                30, "state from both vehicles through the router")
                assert rec.alive(KEYS.daemon_token) and rec.alive(KEYS.vehicle_token(2))
            finally:
                stop.set()
                summary = await daemon
    assert summary["failed"] == "stopped by signal"
    assert json.loads(json.dumps(rec.of(KEYS.state(2))[-1][1]))["id"] == 2


class FakeFleet:
    """A TelemetrySource without a daemon: N vehicles on a circle, links switchable."""

    def __init__(self, n: int) -> None:
        self.event_sinks: list = []
        self.link = dict.fromkeys(range(1, n + 1), "up")

    def vehicle_views(self) -> list[dict]:
        t = time.monotonic()
        return [{"id": i, "state": {"t_s": t, "pos_ned_m": [np.cos(t + i), np.sin(t + i), -1.0],
                                    "vel_ned_m_s": [0.5, 0.0, 0.0], "source": "mocap",
                                    "age_s": 0.01, "mode": "free", "armed": True,
                                    "link": self.link[i], "alarm": False},
                 "drca": {"t_s": t, "in_bound": False, "conflict": False, "mode": "free"}}
                for i in self.link]


async def test_publisher_events_tokens_status_and_watch_cli():
    from gcs.io.telemetry import TelemetryPublisher

    daemon_ep = endpoint()
    fleet = FakeFleet(3)
    publisher = TelemetryPublisher(daemon_zenoh(listen=daemon_ep, rate_hz=50.0), fleet,
                                   status_extra=lambda: {"run": {"started": True}})
    async with publisher, asyncio.TaskGroup() as group:
        task = group.create_task(publisher.run())
        with listener("peer", connect=daemon_ep) as (session, rec):
            await _wait_for(lambda: all(rec.alive(KEYS.vehicle_token(i)) for i in (1, 2, 3)),
                            10, "vehicle tokens")
            for k in range(50):
                fleet.event_sinks[0](float(k), "link_lost", {"vehicle": 2})
            fleet.link[2] = "lost"
            await _wait_for(lambda: rec.alive(KEYS.vehicle_token(2)) is False, 5,
                            "vehicle 2's token to go")
            await _wait_for(lambda: len(rec.of(KEYS.events)) == 50, 5, "50 events")
            replies = await asyncio.gather(*(asyncio.to_thread(query_status, session)
                                             for _ in range(3)))
            watch = await asyncio.create_subprocess_exec(
                sys.executable, "-m", "gcs", "watch", "--once", "--zenoh-connect", daemon_ep,
                "--no-multicast", "--fleet", FLEET, "--timeout-s", "5",
                stdout=asyncio.subprocess.PIPE, stderr=asyncio.subprocess.PIPE)
            out, err = await asyncio.wait_for(watch.communicate(), 20)
        task.cancel()
    assert [p["t_s"] for _, p in rec.of(KEYS.events)] == [float(k) for k in range(50)]
    assert rec.alive(KEYS.vehicle_token(1)) and rec.alive(KEYS.vehicle_token(3))
    assert all(len(r) == 1 and r[0]["run"] == {"started": True} for r in replies)
    assert [v["id"] for v in replies[0][0]["vehicles"]] == [1, 2, 3]
    assert watch.returncode == 0, err.decode()
    text = out.decode()
    assert "daemon alive" in text and "lost (no token)" in text
    assert sum(line.count("│") >= 9 for line in text.splitlines()) == 3     # one row each
    # a cycle of 3 vehicles fits in a 50 Hz tick: p90, since on a loaded machine a single cycle
    # can be descheduled past 20 ms (measured: the first one, 52 ms, at load average 10)
    assert np.percentile(publisher.cycle_s, 90) < 0.02, sorted(publisher.cycle_s)[-5:]


async def test_client_mode_without_router_fails_with_one_clear_error():
    from gcs.io.zenoh_session import TelemetryError, open_session
    from gcs.settings import ZenohSettings

    settings = ZenohSettings(enabled=True, mode="client", connect=(endpoint(),),
                             multicast_scouting=False, connect_timeout_s=0.5)
    with pytest.raises(TelemetryError, match=r"cannot open a client session \(tcp/127"):
        async with open_session(settings):
            pass
