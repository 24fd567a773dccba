"""The daemon against sitl-mock on every MAVLink transport, over real loopback and a pty:
two vehicles sharing one TCP connection that drops mid-flight (and its .tlog read by
mavlogdump), a shared udpin port with a second process spoofing both vehicles, and a serial
radio plus a tcpin link carrying acks meant for another ground station."""

from __future__ import annotations

import asyncio
import json
import struct
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from pymavlink import mavutil

from drca_common.truth_log import read_truth
from gcs.app import run_daemon
from gcs.checks import params_for_mission
from gcs.io.ports import free_tcp_port, free_udp_port
from gcs.log.flightlog import read_log
from gcs.mission import load_mission
from gcs.procs import terminate
from gcs.settings import MocapSettings, Settings, VehicleSettings
from gcs.sim.networked import sim_fleet, sitl_mock
from gcs.sim.truth import grade_truth
from tests.integration.sitl_net import FAST_READY
from tests.integration.spoofer import COMMANDS as SPOOFED_COMMANDS
from tests.integration.stream_hub import Hub, pty_radio, tcp_client, tcp_server
from tests.integration.zenoh_helpers import NO_ZENOH

pytestmark = [pytest.mark.integration, pytest.mark.asyncio, pytest.mark.timeout(120)]

HEAD_ON = """\
vehicle 1, start => (-4, -4);
vehicle 2, start => ( 4,  4);
takeoff 1, alt => 1.0;
takeoff 2, alt => 1.0;
barrier;
goto 1, ( 4,  4), speed => 1.2;
goto 2, (-4, -4), speed => 1.2;
arrive 1, timeout => 40;
arrive 2, timeout => 40;
barrier;
land 1;
land 2;
"""
#: Everything the mission flies stays inside this box [m, north/east].
ENVELOPE_M = 6.5


def _mission(tmp_path: Path) -> Path:
    path = tmp_path / "head_on.mission"
    path.write_text(HEAD_ON)
    return path


def _settings(tmp_path: Path, vehicles, mocap_port: int | None) -> Settings:
    mocap = (MocapSettings(source="none") if mocap_port is None
             else MocapSettings(listen=f"127.0.0.1:{mocap_port}"))
    return Settings(vehicles=tuple(vehicles), mocap=mocap, log_dir=tmp_path, fleet=sim_fleet(),
                    zenoh=NO_ZENOH)


def _tlog_records(path: Path) -> list[tuple[float, bytes]]:
    """Split a .tlog by the MAVLink frame lengths: (timestamp [s], frame)."""
    raw, out, k = path.read_bytes(), [], 0
    while k < len(raw):
        (stamp_us,) = struct.unpack(">Q", raw[k:k + 8])
        magic, length = raw[k + 8], raw[k + 9]
        size = (12 + length + (13 if raw[k + 10] & 1 else 0)) if magic == 0xFD else 8 + length
        out.append((stamp_us / 1e6, raw[k + 8:k + 8 + size]))
        k += 8 + size
    assert k == len(raw)
    return out


async def test_two_vehicles_share_one_tcp_connection_that_drops_and_the_tlog_is_valid(tmp_path):
    path = _mission(tmp_path)
    mocap_port = free_udp_port()
    t_start = time.time()
    # the drop must come mid-flight, not during the realistic start-up (5.4-7.5 s, longer under
    # load): this test is about the TCP transport, so the mock's PX4 is ready in 1.5 s
    async with sitl_mock(path, mocap_port, FAST_READY) as ports, Hub(ports) as hub, \
            tcp_server(hub) as (port, drop):
        endpoint = f"tcp:127.0.0.1:{port}"
        settings = _settings(tmp_path, [VehicleSettings(s, endpoint) for s in (1, 2)], mocap_port)
        task = asyncio.create_task(run_daemon(settings, load_mission(path),
                                              log_path=tmp_path / "run.mcap"))
        await asyncio.sleep(7.0)               # flying toward each other
        drop()
        summary = await task
    t_end = time.time()
    assert summary["completed"] and summary["collisions"] == 0, summary
    ep = summary["link_stats"]["endpoints"][endpoint]
    assert ep["vehicles"] == [1, 2]
    assert ep["connects"] == 2 and ep["disconnects"] == 1, ep   # reconnected, link stayed up
    assert ep["bad_frames"] == 0 and ep["unrouted"] == 0, ep
    assert hub.split_writes > 500                                 # frames split across writes
    assert summary["lost_vehicles"] == []

    tlog = tmp_path / "run.tlog"
    records = _tlog_records(tlog)
    assert all(t_start <= t <= t_end for t, _ in records)
    dump = await asyncio.create_subprocess_exec(
        sys.executable, str(Path(sys.executable).with_name("mavlogdump.py")), "--format",
        "json", str(tlog), stdout=asyncio.subprocess.PIPE, stderr=asyncio.subprocess.PIPE)
    out, err = await dump.communicate()
    assert dump.returncode == 0, err.decode()
    rows = [json.loads(line) for line in out.decode().splitlines() if line.startswith("{")]
    types = [r["meta"]["type"] for r in rows]
    assert len(rows) == len(records) and "BAD_DATA" not in types
    stamps = np.array([r["meta"]["timestamp"] for r in rows])
    assert stamps.min() >= t_start and stamps.max() <= t_end   # the run's dates, not 1988
    commands = {r["data"]["command"] for r in rows if r["meta"]["type"] == "COMMAND_LONG"}
    assert {176, 400, 511}.issubset(commands), commands          # mode, arm/disarm, streams
    acked = {r["data"]["command"] for r in rows if r["meta"]["type"] == "COMMAND_ACK"}
    assert {176, 400}.issubset(acked)
    assert types.count("SET_POSITION_TARGET_LOCAL_NED") >= 400
    received = sum(v["received"] for v in summary["link_stats"]["vehicles"].values())
    sent = sum(v["sent"] for v in summary["link_stats"]["vehicles"].values())
    assert len(rows) == received + sent, (len(rows), received, sent)


async def _spoof(gcs_port: int, sys_id: int):
    proc = await asyncio.create_subprocess_exec(
        sys.executable, "-m", "tests.integration.spoofer", "--to", f"127.0.0.1:{gcs_port}",
        "--sysid", str(sys_id), stdout=asyncio.subprocess.PIPE)
    assert proc.stdout is not None
    assert (await asyncio.wait_for(proc.stdout.readline(), 20)).strip() == b"spoofing"
    return proc


async def test_a_spoofing_process_on_a_shared_udpin_port_changes_nothing(tmp_path):
    """Both vehicles push to one udpin port (PX4 / MAVProxy --out style). A second process
    spoofs vehicle 1 from before the daemon starts (its peer is configured) and vehicle 2 once
    the daemon flies (locked to the first heartbeat): teleporting positions, DENIED acks."""
    path = _mission(tmp_path)
    gcs_port = free_udp_port()
    truth_path = tmp_path / "run.truth"
    shared = ["--gcs", f"127.0.0.1:{gcs_port}", "--gcs-mode", "shared",
              "--truth-log", str(truth_path)]
    spoofers = []
    async with sitl_mock(path, free_udp_port(), shared) as ports:
        try:
            spoofers.append(await _spoof(gcs_port, 1))
            endpoint = f"udpin:127.0.0.1:{gcs_port}"
            settings = _settings(tmp_path, [
                VehicleSettings(1, endpoint, peer=f"127.0.0.1:{ports[1]}"),
                VehicleSettings(2, endpoint)], mocap_port=None)      # flown on telemetry
            task = asyncio.create_task(run_daemon(settings, load_mission(path),
                                                  log_path=tmp_path / "run.mcap"))
            await asyncio.sleep(5.0)
            spoofers.append(await _spoof(gcs_port, 2))
            summary = await task
        finally:
            for proc in spoofers:
                await terminate(proc)
    assert summary["completed"] and summary["collisions"] == 0, summary
    vehicles = summary["link_stats"]["vehicles"]
    assert vehicles["1"]["peer"] == f"127.0.0.1:{ports[1]}"
    assert vehicles["2"]["peer"] == f"127.0.0.1:{ports[2]}"
    # 6 frames per spoofed datagram at 50 Hz: dropped and counted, not believed
    assert vehicles["1"]["wrong_peer"] > 1000 and vehicles["2"]["wrong_peer"] > 300, vehicles
    assert summary["link_stats"]["endpoints"][endpoint]["vehicles"] == [1, 2]
    log = read_log(tmp_path / "run.mcap")
    pos = log.fields["pos_ned_m"][..., :2]
    assert np.all(np.abs(pos[np.isfinite(pos)]) < ENVELOPE_M), np.nanmax(np.abs(pos))
    assert set(log.labels["source"][-1]) == {"telemetry"}
    # judged on sitl-mock's truth, not on the daemon's belief
    params = params_for_mission(load_mission(path))
    truth = grade_truth(read_truth(truth_path.read_bytes()), [1, 2], params.d_sep_m,
                        params.gamma_m)
    assert truth["true_collisions"] == 0, truth
    assert truth["true_min_separation_m"] is not None
    assert abs(truth["true_min_separation_m"] - summary["min_separation_m"]) < 0.25, truth
    # the .tlog holds what was accepted: not one spoofed position or DENIED ack
    tlog = mavutil.mavlink_connection(str(tmp_path / "run.tlog"))
    seen = []
    try:
        while (m := tlog.recv_match()) is not None:
            seen.append(m)
    finally:
        tlog.close()
    assert len(seen) == len(_tlog_records(tmp_path / "run.tlog"))
    assert all(m.get_type() != "BAD_DATA" for m in seen)
    # each vehicle's own local frame (realistic mock: from where it booted, up to 10 m of the
    # mission away), never the spoofer's (40, -40)
    assert all(abs(m.x) < 20.0 for m in seen if m.get_type() == "LOCAL_POSITION_NED")
    # no DENIED mode, arm or land ack (the spoofer's vetoes; the realistic PX4 itself may deny
    # a SET_MESSAGE_INTERVAL for a stream it does not have, so that one cannot tell)
    vetoes = set(SPOOFED_COMMANDS) - {mavutil.mavlink.MAV_CMD_SET_MESSAGE_INTERVAL}
    assert not any(m.result == 2 and m.command in vetoes for m in seen
                   if m.get_type() == "COMMAND_ACK")


async def test_serial_radio_and_tcpin_links_ignore_acks_meant_for_another_gcs(tmp_path):
    """Vehicle 1 behind a telemetry radio (a pty), vehicle 2 connecting to our tcpin port; on
    both buses another ground station's DENIED acks arrive before every real one."""
    path = _mission(tmp_path)
    mocap_port = free_udp_port()
    tcpin_port = free_tcp_port()
    async with sitl_mock(path, mocap_port, FAST_READY) as ports, \
            Hub({1: ports[1]}, deny_acks=True) as radio_hub, \
            Hub({2: ports[2]}, deny_acks=True, seed=2) as tcp_hub, \
            pty_radio(radio_hub) as device, tcp_client(tcp_hub, tcpin_port):
        settings = _settings(tmp_path, [VehicleSettings(1, f"serial:{device}:57600"),
                                        VehicleSettings(2, f"tcpin:127.0.0.1:{tcpin_port}")],
                             mocap_port)
        summary = await run_daemon(settings, load_mission(path), log_path=tmp_path / "run.mcap")
    assert summary["completed"] and summary["collisions"] == 0, summary
    vehicles = summary["link_stats"]["vehicles"]
    for hub, sys_id in ((radio_hub, "1"), (tcp_hub, "2")):
        assert hub.commands_seen >= 4 and hub.denied_sent == 3 * hub.commands_seen
        # every one that arrived was dropped (the last commands' may still be in flight at exit)
        assert 12 <= vehicles[sys_id]["not_for_us"] <= hub.denied_sent, vehicles
    for ep in summary["link_stats"]["endpoints"].values():
        assert ep["bad_frames"] == 0 and ep["unrouted"] == 0, ep
    assert vehicles["1"]["endpoint"] == f"serial:{device}:57600"
    assert vehicles["2"]["peer"].startswith("127.0.0.1:")
    assert hub.split_writes > 100
