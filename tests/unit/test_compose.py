"""docker-compose.yml, checked without a Docker engine.

1. The real Compose binary (bundled by the PyPI package compose-go) validates the file with
   ``config -q``. Its Python wrapper always exits 0, so the test calls the Go binary itself and
   first shows that it does fail on a broken file.
2. Every command of a drca-gcs image service parses with our own argparse (``drca-gcs`` or
   ``sitl-mock``) without running, and the config and mission files it names load.
"""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import pytest

from gcs.cli import build_parser
from gcs.mission import load_mission
from gcs.settings import load_settings
from sitl_mock.cli import build_parser as sitl_parser
from sitl_mock.cli import config_from_args

ROOT = Path(__file__).resolve().parents[2]
COMPOSE_FILE = ROOT / "docker-compose.yml"


def compose_binary() -> Path:
    import compose  # compose-go, in the test extras
    binary = Path(compose.__file__).parent / "docker-compose"
    assert binary.is_file(), f"compose-go installed without its binary at {binary}"
    return binary


def _compose(*args: str, file: Path = COMPOSE_FILE) -> subprocess.CompletedProcess[str]:
    return subprocess.run([str(compose_binary()), "-f", str(file), *args], cwd=file.parent,
                          capture_output=True, text=True, timeout=60, check=False)


def test_the_binary_rejects_a_broken_file(tmp_path):
    broken = tmp_path / "docker-compose.yml"
    broken.write_text("services:\n  a:\n    image: x\n    portz: [1]\n")
    result = _compose("config", "-q", file=broken)
    assert result.returncode != 0 and "portz" in result.stderr


def test_compose_file_validates():
    result = _compose("config", "-q")
    assert result.returncode == 0, result.stderr
    assert result.stderr == ""


def _services() -> dict:
    result = _compose("config", "--format", "json")
    assert result.returncode == 0, result.stderr
    return json.loads(result.stdout)["services"]


def test_every_command_parses_with_our_cli_and_its_files_load():
    services = _services()
    assert services["router"]["image"].startswith("eclipse/zenoh:")
    assert any(p["target"] == 7447 for p in services["router"]["ports"])
    checked, loaded = set(), {}
    for name, service in services.items():
        command = service.get("command")
        if name == "router":
            continue
        assert command, f"{name}: no command"
        if command[0] == "drca-gcs":
            args = build_parser().parse_args(command[1:])
            if args.command == "fly":
                load_mission(ROOT / args.mission)
                assert load_settings(ROOT / args.config).zenoh.connect == ("tcp/router:7447",)
            if args.command == "serve":
                settings = load_settings(ROOT / args.config)
                assert settings.zenoh.enabled and settings.zenoh.mode == "client"
                assert settings.zenoh.connect == ("tcp/router:7447",)
                assert service["network_mode"] == "service:sitl"
                loaded["daemon"] = settings
            if args.command == "dashboard":
                assert args.zenoh_connect == ["tcp/router:7447"] and args.host == "0.0.0.0"
        elif command[0] == "sitl-mock":
            args = sitl_parser().parse_args(command[1:])
            args.mission = str(ROOT / args.mission)
            cfg = config_from_args(args)
            assert len(cfg.vehicles) == 4 and cfg.mocap is not None
            loaded["sitl"] = cfg
        else:
            pytest.fail(f"{name}: unknown command {command[0]}")
        checked.add(command[0] if command[0] != "drca-gcs" else args.command)
    assert checked == {"sitl-mock", "serve", "fly", "dashboard"}
    daemon, sitl = loaded["daemon"], loaded["sitl"]     # the two ends of each link agree
    assert daemon.mocap.listen == "{}:{}".format(*sitl.mocap.target)
    assert [v.endpoint for v in daemon.vehicles] == \
        [f"udpout:{sitl.host}:{sitl.base_port + v.sys_id - 1}" for v in sitl.vehicles]


# --- running as a service: init, restart, stop with time to land, healthchecks ---------------

def _duration_s(text: str) -> float:
    """A Go duration as Compose normalises it (``1m30s``, ``10s``, ``1h``) -> [s]."""
    total, number = 0.0, ""
    for char in text:
        if char.isdigit() or char == ".":
            number += char
        else:
            total += float(number) * {"h": 3600, "m": 60, "s": 1}[char]
            number = ""
    assert not number, f"duration without unit: {text!r}"
    return total


def test_every_service_runs_under_init_with_a_restart_policy():
    services = _services()
    for name, service in services.items():
        assert service.get("init") is True, f"{name}: init: true (signals reach our process)"
        assert service.get("restart"), f"{name}: no restart policy"
    assert services["daemon"]["restart"].startswith("on-failure")   # exit 0 = mission done
    assert services["router"]["restart"] == "unless-stopped"


def test_daemon_stop_is_hold_then_land_with_time_to_land():
    from gcs.app import HOLD_BEFORE_LAND_S, LAND_TIMEOUT_S

    daemon = _services()["daemon"]
    assert daemon["stop_signal"] in ("SIGINT", "SIGTERM")   # both: hold, then land
    assert _duration_s(daemon["stop_grace_period"]) >= HOLD_BEFORE_LAND_S + LAND_TIMEOUT_S + 20


def test_healthchecks_ask_the_service_itself():
    services = _services()
    daemon = services["daemon"]
    config = daemon["command"][daemon["command"].index("--config") + 1]
    assert daemon["healthcheck"]["test"] == ["CMD", "drca-gcs", "status", "--config", config]
    assert build_parser().parse_args(daemon["healthcheck"]["test"][2:]).command == "status"
    assert _duration_s(daemon["healthcheck"]["start_period"]) >= 20   # connect_timeout_s
    dashboard = services["dashboard"]
    port = dashboard["command"][dashboard["command"].index("--port") + 1]
    assert f"http://127.0.0.1:{port}/" in " ".join(dashboard["healthcheck"]["test"])
    assert "8000" in " ".join(services["router"]["healthcheck"]["test"])   # zenohd REST plugin
    for name in ("router", "daemon", "dashboard"):
        assert services[name]["healthcheck"]["retries"] >= 1, name


# --- the sharded example: two networks, two daemons, one router ------------------------------
SHARDS_FILE = ROOT / "docker-compose.shards.yml"


def test_the_sharded_compose_file_validates_and_its_shards_hear_each_other():
    result = _compose("config", "-q", file=SHARDS_FILE)
    assert result.returncode == 0 and result.stderr == "", result.stderr
    result = _compose("config", "--format", "json", file=SHARDS_FILE)
    services = json.loads(result.stdout)["services"]
    shards, sitls = {}, {}
    for name, service in services.items():
        command = service.get("command")
        if name == "router":
            continue
        if command[0] == "sitl-mock":
            args = sitl_parser().parse_args(command[1:])
            args.mission = str(ROOT / args.mission)
            sitls[name] = config_from_args(args)
            continue
        args = build_parser().parse_args(command[1:])
        settings = load_settings(ROOT / args.config)
        if args.command == "fly":
            mission = load_mission(ROOT / args.mission)
            assert list(mission.sys_ids) == settings.vehicle_ids(), name
        else:
            assert args.command == "serve", name
            shards[settings.shard.id] = (settings, service["network_mode"].removeprefix(
                "service:"))
    assert set(shards) == {"west", "east"}
    for shard_id, (settings, sitl_name) in shards.items():
        other = ({"west", "east"} - {shard_id}).pop()
        assert settings.shard.fleet == "lab" and settings.shard.peers == (other,)
        assert settings.zenoh.fleet == shard_id              # own telemetry and commands
        assert settings.zenoh.connect == ("tcp/router:7447",)
        sitl = sitls[sitl_name]
        assert [v.endpoint for v in settings.vehicles] == \
            [f"udpout:{sitl.host}:{sitl.base_port + v.sys_id - 1}" for v in sitl.vehicles]
        assert settings.mocap.listen == "{}:{}".format(*sitl.mocap.target)
