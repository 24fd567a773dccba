"""contrib/drca-gcs.service, checked statically (docs/service.md).

1. ``systemd-analyze verify`` accepts it (its ExecStart binary swapped for one that exists
   here), and rejects the same file with a misspelt key, so the check can fail.
2. Its values keep the service's promises: stop = the daemon's SIGINT path (hold, then land)
   with time to land, restart on failure but not on bad configuration, a dedicated user.
"""

from __future__ import annotations

import configparser
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from gcs.app import HOLD_BEFORE_LAND_S, LAND_TIMEOUT_S
from gcs.cli import build_parser
from gcs.commands.common import EXIT_BAD_INPUT, EXIT_INTERRUPTED

ROOT = Path(__file__).resolve().parents[2]
UNIT = ROOT / "contrib" / "drca-gcs.service"
INSTALLED_BINARY = "/opt/drca-gcs/venv/bin/drca-gcs"
#: the daemon's own stop (hold, then land) plus this much margin fits in TimeoutStopSec
STOP_MARGIN_S = 20.0


def _unit() -> configparser.ConfigParser:
    parser = configparser.ConfigParser(interpolation=None, strict=True)
    parser.optionxform = str          # systemd keys are case-sensitive
    parser.read_string(UNIT.read_text())
    return parser


def _verify(text: str, tmp_path: Path) -> subprocess.CompletedProcess[str]:
    binary = shutil.which("drca-gcs") or sys.executable
    unit = tmp_path / "drca-gcs.service"
    unit.write_text(text.replace(INSTALLED_BINARY, binary))
    analyze = shutil.which("systemd-analyze")
    assert analyze, "systemd-analyze is needed (apt-get install systemd)"
    return subprocess.run([analyze, "verify", str(unit)], capture_output=True, text=True,
                          timeout=60, check=False)


def test_systemd_analyze_verifies_the_unit(tmp_path):
    result = _verify(UNIT.read_text(), tmp_path)
    assert result.returncode == 0 and result.stderr == "", result.stderr


def test_systemd_analyze_rejects_a_misspelt_key(tmp_path):
    result = _verify(UNIT.read_text().replace("KillSignal=", "KillSignl="), tmp_path)
    assert "KillSignl" in result.stderr


def test_exec_start_is_the_documented_command():
    argv = shlex.split(_unit()["Service"]["ExecStart"])
    assert argv == [INSTALLED_BINARY, "serve", "--config", "/etc/drca-gcs/lab.toml",
                    "--log-format", "json"]
    args = build_parser().parse_args(argv[1:])
    assert (args.command, args.log_format) == ("serve", "json")


def test_stop_is_hold_then_land_with_time_to_land():
    service = _unit()["Service"]
    assert service["KillSignal"] in ("SIGINT", "SIGTERM")     # both run hold, then land
    assert service["KillMode"] == "mixed"                   # the daemon alone gets the signal
    assert float(service["TimeoutStopSec"]) >= HOLD_BEFORE_LAND_S + LAND_TIMEOUT_S + STOP_MARGIN_S
    assert str(EXIT_INTERRUPTED) in service["SuccessExitStatus"].split()


@pytest.mark.parametrize(("section", "key", "expected"), [
    ("Service", "Restart", "on-failure"),
    ("Service", "RestartPreventExitStatus", str(EXIT_BAD_INPUT)),
    ("Service", "Type", "simple"),
    ("Install", "WantedBy", "multi-user.target"),
])
def test_restart_policy_and_install(section, key, expected):
    assert _unit()[section][key] == expected


def test_restarts_are_limited_and_the_user_is_dedicated():
    unit = _unit()
    assert int(unit["Unit"]["StartLimitBurst"]) <= 10
    assert float(unit["Unit"]["StartLimitIntervalSec"]) >= 60
    assert float(unit["Service"]["RestartSec"]) >= 1
    assert unit["Service"]["User"] == "drca-gcs" != "root"
    assert unit["Service"]["NoNewPrivileges"] == "yes"
