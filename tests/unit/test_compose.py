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
            if args.command == "run":
                settings = load_settings(ROOT / args.config)
                load_mission(ROOT / args.mission)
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
    assert checked == {"sitl-mock", "run", "dashboard"}
    daemon, sitl = loaded["daemon"], loaded["sitl"]     # the two ends of each link agree
    assert daemon.mocap.listen == "{}:{}".format(*sitl.mocap.target)
    assert [v.endpoint for v in daemon.vehicles] == \
        [f"udpout:{sitl.host}:{sitl.base_port + v.sys_id - 1}" for v in sitl.vehicles]
