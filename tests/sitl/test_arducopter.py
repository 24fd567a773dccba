"""Real ArduCopter SITL, cold-started, flown by ``python -m gcs run --config`` (make test-sitl).

The truth is the simulator's own state (SIM_STATE on each instance's second serial port, read by
the test), never the daemon's telemetry or its fleet frame.
"""

from __future__ import annotations

import json
import re
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from gcs.core.params import DrcaParams
from gcs.io.geo import geodetic_of
from gcs.mission import load_mission
from tests.sitl.ardupilot import REPO, ArduCopter, arducopters

pytestmark = [pytest.mark.sitl, pytest.mark.timeout(600)]
FLEET_ORIGIN = (-35.363261, 149.165230, 584.0)
SCENARIO1 = REPO / "missions/scenario1_head_on.mission"


def _config(tmp_path: Path, aps: list[ArduCopter]) -> Path:
    vehicles = "".join(f'[[vehicle]]\nsystem_id = {k + 1}\n'
                       f'endpoint = "udpin:127.0.0.1:{ap.gcs_port}"\n'
                       for k, ap in enumerate(aps))
    path = tmp_path / "fleet.toml"
    path.write_text(f'[gcs]\nlog_dir = "{tmp_path}"\nconnect_timeout_s = 30\n'
                    f'ready_timeout_s = 120\n[mocap]\nsource = "none"\n'
                    f'[fleet]\norigin = {list(FLEET_ORIGIN)}\nstart_tolerance_m = 1.0\n'
                    f'{vehicles}')
    return path


def _run(config: Path, mission: Path, timeout_s: float) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "gcs", "run", "--config", str(config),
                           "--mission", str(mission), "--json"],
                          capture_output=True, text=True, timeout=timeout_s, cwd=REPO)


def _homes(offset_ne_m: tuple[float, float] = (0.0, 0.0)) -> list[tuple[float, float, float]]:
    mission = load_mission(SCENARIO1)
    return [geodetic_of((v.start_ne_m[0] + offset_ne_m[0], v.start_ne_m[1] + offset_ne_m[1],
                         0.0), FLEET_ORIGIN) for v in mission.vehicles]


def _left_offsets_m(track_ne: np.ndarray, start: np.ndarray, goal: np.ndarray) -> np.ndarray:
    """Signed distance of each point from the straight start->goal line, + to the left of the
    direction of travel (NED: the left of heading (n, e) is (e, -n))."""
    d = (goal - start) / np.linalg.norm(goal - start)
    left = np.array([d[1], -d[0]])
    return (track_ne - start) @ left


def test_scenario1_two_arducopters_at_separate_homes_pass_left_and_land(tmp_path):
    mission = load_mission(SCENARIO1)
    with arducopters(_homes(), tmp_path) as aps:
        for ap in aps:
            ap.real_time()
        result = _run(_config(tmp_path, aps), SCENARIO1, timeout_s=180)
        time.sleep(2.0)                      # the last heartbeats (disarmed) reach the test
        truths = [ap.link.truth for ap in aps]
    assert result.returncode == 0, result.stderr[-3000:]
    summary = json.loads(result.stdout)
    assert summary["completed"] is True and summary["collisions"] == 0, summary
    d_sep_m = DrcaParams().d_sep_m
    tracks = [t.ned_m(FLEET_ORIGIN) for t in truths]
    times = [np.array(t.t_s) for t in truths]
    for k, (v, track) in enumerate(zip(mission.vehicles, tracks, strict=True)):
        assert truths[k].ever_armed and not truths[k].armed_now, truths[k].armed_t_s
        assert np.linalg.norm(track[0, :2] - v.start_ne_m) < 0.5, (k + 1, track[0])
        assert -track[:, 2].min() > 0.8, f"vehicle {k + 1} never reached its 1 m altitude"
        assert abs(track[-1, 2]) < 0.3, f"vehicle {k + 1} ended at {track[-1]}"
        goal = np.asarray(mission.vehicles[1 - k].start_ne_m, float)
        airborne = -track[:, 2] > 0.5
        lateral = _left_offsets_m(track[airborne, :2], np.asarray(v.start_ne_m, float), goal)
        assert lateral.max() > 0.3, f"vehicle {k + 1}: no deviation (max left {lateral.max()})"
        assert lateral.min() > -0.3, f"vehicle {k + 1} went right by {-lateral.min():.2f} m"
        assert np.linalg.norm(track[-1, :2] - goal) < 1.0, (k + 1, track[-1], goal)
    # vehicle 2 interpolated onto vehicle 1's sample times, while both fly
    both = (times[0] >= times[1][0]) & (times[0] <= times[1][-1])
    other = np.column_stack([np.interp(times[0][both], times[1], tracks[1][:, j])
                             for j in range(3)])
    flying = (-tracks[0][both, 2] > 0.3) & (-other[:, 2] > 0.3)
    sep = np.linalg.norm(tracks[0][both][flying, :2] - other[flying, :2], axis=1)
    assert sep.size > 100 and sep.min() >= d_sep_m, f"true separation {sep.min():.3f} m"
    print(f"true min separation {sep.min():.3f} m; daemon's {summary['min_separation_m']:.3f} m; "
          f"mission {summary['duration_s']} s")


def test_vehicles_booted_5_m_from_their_starts_are_refused_before_arming(tmp_path):
    with arducopters(_homes(offset_ne_m=(0.0, 5.0)), tmp_path) as aps:
        result = _run(_config(tmp_path, aps), SCENARIO1, timeout_s=200)
        truths = [ap.link.truth for ap in aps]
    assert result.returncode == 2, (result.returncode, result.stderr[-2000:])
    last = result.stderr.strip().splitlines()[-1]
    found = re.search(r"vehicle 1 is at \(north (\S+), east (\S+)\) m in the fleet frame, "
                      r"(\S+) m from its mission start \(north -5.00, east -5.00\)", last)
    assert found, last
    north, east, dist = (float(x) for x in found.groups())
    assert abs(north + 5.0) < 0.3 and abs(east) < 0.3 and abs(dist - 5.0) < 0.3, last
    assert not any(t.ever_armed for t in truths), [t.armed_t_s for t in truths]
