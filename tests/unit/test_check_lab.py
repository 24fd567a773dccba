"""``drca-gcs check MISSION --config FILE``: the mission against the lab (issue 13)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
CONFIG = """\
[[vehicle]]
system_id = 1
endpoint = "udpout:127.0.0.1:18570"
[[vehicle]]
system_id = 2
endpoint = "udpout:127.0.0.1:18571"
[geofence]
north_min_m = -9.0
north_max_m = 9.0
east_min_m = -12.0
east_max_m = 12.0
margin_m = 1.0
"""
ONE = "vehicle 1, start => (0, 0);\ntakeoff 1, alt => 1;\ngoto 1, ({n}, 0), speed => 1;\nland 1;\n"
TWO = ("vehicle 1, start => (0, 0);\nvehicle 2, start => (0, 4);\n"
       "takeoff 1, alt => 1;\ngoto 1, (2, 0), speed => 1;\nland 1;\n")


def _check(tmp_path: Path, mission: str, *flags: str) -> tuple[int, list[str]]:
    (tmp_path / "lab.toml").write_text(CONFIG)
    (tmp_path / "m.mission").write_text(mission)
    done = subprocess.run([sys.executable, "-m", "gcs", "check", str(tmp_path / "m.mission"),
                           "--config", str(tmp_path / "lab.toml"), *flags],
                          capture_output=True, text=True, cwd=ROOT)
    return done.returncode, done.stderr.splitlines()


@pytest.mark.parametrize(("mission", "flags", "code", "says"), [
    (TWO, (), 0, None),
    (ONE.format(n=2), (), 2, "configured vehicle(s) [2] are not in the mission"),
    (ONE.format(n=2), ("--allow-idle",), 0, None),
    (ONE.format(n=8.5), ("--allow-idle",), 2, "m.mission:3:1: goto (8.5, 0) of vehicle 1 is "
                                               "outside the config's geofence"),
    (TWO.replace("vehicle 2", "vehicle 3").replace("goto 1", "goto 1"), ("--allow-idle",), 2,
     "vehicle(s) [3] have no [[vehicle]] in the config"),
])
def test_check_against_the_lab(tmp_path, mission, flags, code, says):
    rc, err = _check(tmp_path, mission, *flags)
    assert rc == code, err
    if says is not None:
        assert len(err) == 1 and says in err[0], err


def test_check_with_a_config_reports_the_configs_drca_not_the_thesis_defaults(tmp_path):
    """The daemon flies the config's [drca] (the barrier by default, gamma 9 m): ``check
    --config`` shows those parameters, and without a config the thesis's (gamma 6 m)."""
    (tmp_path / "lab.toml").write_text(CONFIG)
    (tmp_path / "m.mission").write_text(TWO)
    with_config = subprocess.run(
        [sys.executable, "-m", "gcs", "check", str(tmp_path / "m.mission"), "--config",
         str(tmp_path / "lab.toml")], capture_output=True, text=True, cwd=ROOT, check=True)
    alone = subprocess.run([sys.executable, "-m", "gcs", "check", str(tmp_path / "m.mission")],
                           capture_output=True, text=True, cwd=ROOT, check=True)
    assert "gamma 9 m" in with_config.stdout and "maneuver barrier" in with_config.stdout
    assert "gamma 6 m" in alone.stdout and "maneuver all_turn_left" in alone.stdout
