"""Telemetry pieces without a network: the thread bridge, the fleet view, the terminal frame,
the key space and the [zenoh] settings."""

from __future__ import annotations

import asyncio
import json
import math
import threading

import pytest

from gcs.dashboard.server import frame
from gcs.dashboard.terminal import render_text
from gcs.errors import ConfigError
from gcs.io.telemetry import _Cadence, mission_summary
from gcs.io.telemetry_client import FleetView
from gcs.io.zenoh_session import Keys, ThreadBridge, dumps, parse_key, zenoh_config
from gcs.mission import parse_mission
from gcs.settings import ZenohSettings, load_settings

KEYS = Keys("lab")


@pytest.mark.asyncio
async def test_bridge_wakes_the_loop_once_per_batch():
    bridge: ThreadBridge[int] = ThreadBridge(asyncio.get_running_loop())

    def produce() -> None:
        for i in range(1000):
            bridge.push(i)

    worker = threading.Thread(target=produce)
    worker.start()
    worker.join()                     # the loop is blocked meanwhile: one batch, one wake-up
    assert await bridge.batch() == list(range(1000))
    assert bridge.wakeups == 1
    bridge.push(1000)
    assert await bridge.batch() == [1000] and bridge.wakeups == 2


@pytest.mark.asyncio
async def test_bridge_drops_oldest_past_capacity():
    bridge: ThreadBridge[int] = ThreadBridge(asyncio.get_running_loop(), capacity=3)
    for i in range(5):
        bridge.push(i)
    assert bridge.drain() == [2, 3, 4] and bridge.dropped == 2


def test_key_space():
    assert KEYS.state(3) == "drca/lab/vehicle/3/state"
    assert parse_key(KEYS, "drca/lab/vehicle/3/drca") == ("drca", 3)
    assert parse_key(KEYS, "drca/lab/vehicle/12") == ("vehicle", 12)
    assert parse_key(KEYS, "drca/lab/daemon") == ("daemon", None)
    assert parse_key(KEYS, "drca/lab/events") == ("events", None)
    assert parse_key(KEYS, "drca/lab/other/thing") == ("", None)


def test_dumps_is_strict_json():
    assert dumps({"a": math.nan, "b": [1.0, math.inf], "c": "NaN"}) == \
        '{"a":null,"b":[1.0,null],"c":"NaN"}'


def test_cadence_skips_late_cycles_instead_of_catching_up():
    c = _Cadence(20.0, now_s=0.0)
    assert c.due(0.0) and not c.due(0.01) and c.due(0.05)
    assert c.due(0.5)                 # 9 periods late: one cycle, then the next period
    assert not c.due(0.52) and c.due(0.55)


def test_mission_summary_lists_goto_waypoints():
    mission = parse_mission("vehicle 1, start => (0, 0);\nvehicle 2, start => (4, 0), "
                            "drca => 0;\ntakeoff 1, alt => 1;\ngoto 1, (3, 4), speed => 1;\n"
                            "goto 1, (5, 6), speed => 1;\nland 1;\n")
    summary = mission_summary(mission)
    assert summary["vehicles"][0]["waypoints_ne_m"] == [[3.0, 4.0], [5.0, 6.0]]
    assert summary["vehicles"][1] == {"id": 2, "drca": False, "start_ne_m": [4.0, 0.0],
                                      "waypoints_ne_m": []}


def _state(sys_id: int, n: float, e: float, **kw) -> dict:
    return {"id": sys_id, "t_s": 3.0, "pos_ned_m": [n, e, -1.0], "vel_ned_m_s": [0.6, 0.8, 0.0],
            "source": "mocap", "age_s": 0.01, "mode": "maneuver", "armed": True, "link": "up",
            "alarm": False, "wall_time_unix_s": 0.0, **kw}


def _view() -> FleetView:
    view = FleetView("lab")
    view.apply(("alive", "drca/lab/daemon", None), 0.0)
    for sys_id, (n, e) in {1: (0.0, 0.0), 2: (3.0, 4.0)}.items():
        view.apply(("alive", KEYS.vehicle_token(sys_id), None), 0.0)
        view.apply(("put", KEYS.state(sys_id), _state(sys_id, n, e)), 9.5)
        view.apply(("put", KEYS.drca(sys_id), {"id": sys_id, "conflict": sys_id == 2,
                                               "in_bound": True}), 9.5)
    view.apply(("gone", KEYS.vehicle_token(1), None), 9.8)
    view.apply(("put", KEYS.events, {"seq": 1, "t_s": 2.5, "kind": "conflict_entered",
                                     "vehicle": 2}), 9.9)
    view.apply(("status", KEYS.status, {"fleet": "lab", "params": {"d_sep_m": 1.0},
                                        "run": {"started": True, "done": False},
                                        "mission": {"name": "head_on"},
                                        "metrics": {"min_margin_m": 0.42}, "vehicles": []}),
               9.9)
    return view


def test_fleet_view_folds_samples_tokens_events_status():
    view = _view()
    assert view.daemon_alive and not view.vehicles[1].alive and view.vehicles[2].alive
    assert view.vehicles[2].drca["conflict"] and view.vehicles[1].rx_s == 9.5
    assert view.pair_margins_m() == {"1-2": pytest.approx(4.0)}
    assert view.event_count == 1 and view.events_after(0)[0]["vehicle"] == 2
    assert view.events_after(1) == []
    out = frame(view, 10.0, events_since=0)
    assert out["vehicles"]["2"]["rx_age_s"] == pytest.approx(0.5)
    assert "vehicles" not in out["status"] and len(out["events"]) == 1


def test_watch_renders_one_frame_to_text():
    text = render_text(_view(), now_s=10.0)
    lines = text.splitlines()
    assert "fleet lab" in lines[0] and "daemon alive" in lines[0] and "head_on" in lines[0]
    assert "0.42" in lines[0]
    row1 = next(line for line in lines if line.strip().startswith("│ 1") or " 1 │" in line)
    row2 = next(line for line in lines if " 2 │" in line)
    assert "maneuver" in row2 and "YES" in row2 and "mocap" in row2 and "1.00" in row2
    assert "no token" in row1 and "YES" not in row1
    assert "0.5" in row2                              # rx age [s]
    assert any("conflict_entered" in line and "2" in line for line in lines)


def test_zenoh_settings_validate_and_load(tmp_path):
    with pytest.raises(ConfigError, match="client mode needs"):
        ZenohSettings(mode="client")
    with pytest.raises(ConfigError, match=r"zenoh\.fleet"):
        ZenohSettings(fleet="a/b")
    with pytest.raises(ConfigError, match="drca_rate_hz"):
        ZenohSettings(drca_rate_hz=0)
    path = tmp_path / "c.toml"
    path.write_text('[zenoh]\nenabled = true\nmode = "client"\nconnect = ["tcp/router:7447"]\n'
                    'rate_hz = 10\ndrca_rate_hz = 5\nconnect_timeout_s = 3\n'
                    '[[vehicle]]\nsystem_id = 1\nendpoint = "udpout:127.0.0.1:18570"\n')
    z = load_settings(path).zenoh
    assert (z.mode, z.connect, z.rate_hz, z.drca_rate_hz) == ("client", ("tcp/router:7447",),
                                                              10, 5)


def test_daemon_views_rows_are_json_ready():
    import numpy as np

    from gcs.daemon import _rows

    assert _rows(np.array([[1.0, np.nan], [np.inf, 2.0]])) == [[1.0, None], [None, 2.0]]
    assert _rows(np.array([0.5, 2.0])) == [0.5, 2.0]
    assert all(type(x) is float for x in _rows(np.array([0.5, np.nan]))[:1])


def test_no_zenoh_table_means_a_loopback_peer_on_7447_without_multicast(tmp_path):
    """Issue 11: with no [zenoh] table the daemon publishes, on this machine only."""
    path = tmp_path / "c.toml"
    path.write_text('[[vehicle]]\nsystem_id = 1\nendpoint = "udpout:127.0.0.1:18570"\n')
    z = load_settings(path).zenoh
    assert z == ZenohSettings()
    assert (z.enabled, z.mode, z.listen, z.connect, z.multicast_scouting) == \
        (True, "peer", ("tcp/127.0.0.1:7447",), (), False)
    config = zenoh_config(z)                          # what the session is really opened with
    assert json.loads(config.get_json("mode")) == "peer"
    assert json.loads(config.get_json("listen/endpoints")) == ["tcp/127.0.0.1:7447"]
    assert json.loads(config.get_json("scouting/multicast/enabled")) is False


def test_a_client_session_never_listens():
    z = ZenohSettings(mode="client", connect=("tcp/router:7447",))
    assert z.listen == ("tcp/127.0.0.1:7447",)        # the default stays, but is not used
    assert json.loads(zenoh_config(z).get_json("listen/endpoints")) == []


def _flown_then_gone() -> FleetView:
    """Vehicle 1 flies east in 0.1 m steps with an alarm, a low battery and a warning text;
    then the daemon's token goes (killed) at t = 20 s."""
    view = _view()
    for k in range(11):
        view.apply(("put", KEYS.state(1), _state(
            1, 0.0, 0.1 * k, alarm=True, autopilot_mode="OFFBOARD", battery_voltage_v=14.8,
            battery_remaining_pct=23.0, statustext={"severity": 4, "text": "Low battery"})),
            10.0 + 0.05 * k)
    view.apply(("put", KEYS.state(2), _state(2, 3.0, 4.01)), 10.5)   # < TRAIL_STEP_M: no point
    view.apply(("gone", KEYS.daemon_token, None), 20.0)
    return view


def test_a_gone_daemon_and_old_samples_are_shown_as_such():
    view = _flown_then_gone()
    assert not view.daemon_alive and view.daemon_seen
    assert view.vehicles[1].stale(now_s=12.0) and not view.vehicles[1].stale(now_s=10.6)
    out = frame(view, 22.5)
    assert (out["daemon_alive"], out["daemon_seen"]) == (False, True)
    assert out["rx_age_s"] == pytest.approx(12.0)         # last sample of any kind at 10.5
    assert out["vehicles"]["1"]["stale"] and out["vehicles"]["1"]["rx_age_s"] == \
        pytest.approx(12.0)
    text = render_text(view, now_s=22.5)
    header = text.splitlines()[0]
    assert "daemon OFFLINE (last heard 12 s ago" in header and "last known: flying" in header
    assert "daemon alive" not in text
    row1 = next(line for line in text.splitlines() if " 1 │" in line)
    assert "stale 12.0" in row1
    never = FleetView("lab")
    assert "daemon: no token" in render_text(never, now_s=1.0)   # never seen: not "offline"


def test_watch_shows_armed_autopilot_mode_alarm_battery_and_statustext():
    text = render_text(_flown_then_gone(), now_s=10.6)
    row1 = next(line for line in text.splitlines() if " 1 │" in line)
    for shown in ("ARMED", "OFFBOARD", "ALARM", "23 % 14.8 V", "Low battery"):
        assert shown in row1, (shown, row1)
    row2 = next(line for line in text.splitlines() if " 2 │" in line)
    assert "ALARM" not in row2 and "OFFBOARD" not in row2


def test_trails_keep_a_point_per_step_and_go_to_new_streams_only():
    view = _flown_then_gone()
    trail = list(view.vehicles[1].trail_ne_m)
    assert trail == [(0.0, 0.0)] + [(0.0, pytest.approx(0.1 * k)) for k in range(1, 11)]
    assert list(view.vehicles[2].trail_ne_m) == [(3.0, 4.0)]
    first = frame(view, 10.6, trails=True)
    assert first["vehicles"]["1"]["trail_ne_m"][-1] == [0.0, pytest.approx(1.0)]
    assert "trail_ne_m" not in frame(view, 10.6)["vehicles"]["1"]


def test_listeners_connect_to_the_default_endpoint_and_sim_listens_there():
    import argparse

    from gcs.commands.telemetry_args import (
        add_publisher_flags,
        add_zenoh_flags,
        publisher_zenoh_from_args,
        zenoh_from_args,
    )

    listener_parser, sim_parser = argparse.ArgumentParser(), argparse.ArgumentParser()
    add_zenoh_flags(listener_parser)
    add_publisher_flags(sim_parser)
    z = zenoh_from_args(listener_parser.parse_args([]))
    assert (z.mode, z.connect, z.listen, z.multicast_scouting) == \
        ("peer", ("tcp/127.0.0.1:7447",), (), False)          # never takes the daemon's port
    assert zenoh_from_args(listener_parser.parse_args(["--multicast"])).multicast_scouting
    assert zenoh_from_args(listener_parser.parse_args(
        ["--zenoh-connect", "tcp/10.0.0.5:7447"])).connect == ("tcp/10.0.0.5:7447",)
    assert publisher_zenoh_from_args(sim_parser.parse_args([])) == ZenohSettings()
    moved = publisher_zenoh_from_args(sim_parser.parse_args(
        ["--zenoh-listen", "tcp/0.0.0.0:7450", "--fleet", "f2"]))
    assert (moved.enabled, moved.listen, moved.fleet) == (True, ("tcp/0.0.0.0:7450",), "f2")
    assert not publisher_zenoh_from_args(sim_parser.parse_args(["--no-zenoh"])).enabled


def test_listeners_log_in_with_a_user_and_password_file(tmp_path):
    import argparse

    from gcs.commands.telemetry_args import add_zenoh_flags, zenoh_from_args
    from gcs.errors import ConfigError

    parser = argparse.ArgumentParser()
    add_zenoh_flags(parser)
    secret = tmp_path / "pw"
    secret.write_text("s3cret\n")
    z = zenoh_from_args(parser.parse_args(["--zenoh-user", "ops",
                                           "--zenoh-password-file", str(secret)]))
    assert (z.auth.user, z.auth.password()) == ("ops", "s3cret")
    assert zenoh_from_args(parser.parse_args([])).auth.user is None
    with pytest.raises(ConfigError, match="password_file"):      # one without the other
        zenoh_from_args(parser.parse_args(["--zenoh-user", "ops"]))
    with pytest.raises(ConfigError, match="pw2"):                 # a file that is not there
        zenoh_from_args(parser.parse_args(["--zenoh-user", "ops", "--zenoh-password-file",
                                           str(tmp_path / "pw2")]))


def test_sessions_never_use_shared_memory():
    """Issue 11 soak: Zenoh's shared-memory pool (16 MB mapped, 8 MB of heap) came with the
    first status reply above 3 KB; every session is opened with it off."""
    for z in (ZenohSettings(), ZenohSettings(mode="client", connect=("tcp/router:7447",))):
        shm = json.loads(zenoh_config(z).get_json("transport/shared_memory"))
        assert shm["enabled"] is False
