"""Checks shared by the real-autopilot head-on tests: the truth is the simulator's, not ours."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np

from gcs.io.geo import geodetic_of
from gcs.log.flightlog import read_log
from gcs.mission.model import Mission
from tests.sitl.ardupilot import REPO, Truth


def fleet_config(tmp_path: Path, endpoints: list[str], origin: tuple[float, float, float],
                 extra: str = "", failsafe: str = "set", telemetry_error_m: float = 0.4) -> Path:
    """Vehicles flown on their own GPS telemetry: DRCA keeps ``telemetry_error_m`` per vehicle
    on top of d_sep (fleet.telemetry_error_m). 0.4 m: PX4 SITL's GPS estimate was 0.15-0.23 m
    off its truth, and DRCA itself, with PX4's response lag, came 0.17 m inside the separation
    it aimed for (one run with 0.25: 1.83 m believed, 1.372 m true, for d_sep 1.5 m)."""
    vehicles = "".join(f'[[vehicle]]\nsystem_id = {k + 1}\nendpoint = "{e}"\n'
                       for k, e in enumerate(endpoints))
    path = tmp_path / "fleet.toml"
    path.write_text(f'[gcs]\nlog_dir = "{tmp_path}"\nconnect_timeout_s = 30\n'
                    f'ready_timeout_s = 120\nfailsafe = "{failsafe}"\n[mocap]\nsource = "none"\n'
                    f'[zenoh]\nenabled = false\n'
                    f'[fleet]\norigin = {list(origin)}\nstart_tolerance_m = 1.0\n'
                    f'telemetry_error_m = {telemetry_error_m}\n{extra}'
                    f'{vehicles}')
    return path


def run_daemon(config: Path, mission: Path, timeout_s: float) -> subprocess.CompletedProcess[str]:
    """``python -m gcs run --config`` as a user runs it."""
    return subprocess.run([sys.executable, "-m", "gcs", "run", "--config", str(config),
                           "--mission", str(mission), "--json"],
                          capture_output=True, text=True, timeout=timeout_s, cwd=REPO)


def homes_at_starts(mission: Mission, origin: tuple[float, float, float],
                    offset_ne_m: tuple[float, float] = (0.0, 0.0)
                    ) -> list[tuple[float, float, float]]:
    """Where to boot each vehicle: its mission start (plus an offset) in the fleet frame."""
    return [geodetic_of((v.start_ne_m[0] + offset_ne_m[0], v.start_ne_m[1] + offset_ne_m[1],
                         0.0), origin) for v in mission.vehicles]


def left_offsets_m(track_ne: np.ndarray, start: np.ndarray, goal: np.ndarray) -> np.ndarray:
    """Signed distance of each point from the straight start->goal line, + to the left of the
    direction of travel (NED: the left of heading (n, e) is (e, -n))."""
    d = (goal - start) / np.linalg.norm(goal - start)
    return (track_ne - start) @ np.array([d[1], -d[0]])


def check_head_on(result: subprocess.CompletedProcess[str], mission: Mission,
                  truths: list[Truth], origin: tuple[float, float, float],
                  min_alt_m: float, save_to: Path) -> str:
    """Exit 0, ``completed``; they passed each on its own left, each reached the other's start,
    landed and is disarmed; true separation >= the d_sep the daemon flew (read from its flight
    log, so the check cannot hold the truth to a smaller number than the one configured).
    Returns a one-line measurement. The true
    tracks are saved to ``save_to`` (npz: t_s_<k>, ned_m_<k> in the fleet frame)."""
    np.savez(save_to, **{f"t_s_{k}": np.array(t.t_s) for k, t in enumerate(truths)},
             **{f"ned_m_{k}": t.ned_m(origin) for k, t in enumerate(truths)})
    assert result.returncode == 0, result.stderr[-3000:]
    summary = json.loads(result.stdout)
    assert summary["completed"] is True and summary["collisions"] == 0, summary
    tracks = [t.ned_m(origin) for t in truths]
    times = [np.array(t.t_s) for t in truths]
    for k, (v, track, truth) in enumerate(zip(mission.vehicles, tracks, truths, strict=True)):
        ground_d = track[0, 2]
        height = ground_d - track[:, 2]
        assert truth.ever_armed and not truth.armed_now, (k + 1, truth.armed_t_s)
        assert np.linalg.norm(track[0, :2] - v.start_ne_m) < 1.0, (k + 1, track[0])
        assert height.max() > min_alt_m, f"vehicle {k + 1} reached only {height.max():.2f} m"
        assert height[-1] < 0.3, f"vehicle {k + 1} ended {height[-1]:.2f} m up"
        goal = np.asarray(mission.vehicles[1 - k].start_ne_m, float)
        # where it truly landed: the arrive radius (0.3 m), the GPS estimate's error (PX4 SIH:
        # up to 1.2 m, docs/autopilots.md) and the drift of the landing, on a 14 m leg
        assert np.linalg.norm(track[-1, :2] - goal) < 2.0, (k + 1, track[-1], goal)
    both = (times[0] >= times[1][0]) & (times[0] <= times[1][-1])
    other = np.column_stack([np.interp(times[0][both], times[1], tracks[1][:, j])
                             for j in range(3)])
    h0 = tracks[0][0, 2] - tracks[0][both, 2]
    h1 = tracks[1][0, 2] - other[:, 2]
    flying = (h0 > 0.3) & (h1 > 0.3)
    sep = np.linalg.norm(tracks[0][both][flying, :2] - other[flying, :2], axis=1)
    d_sep_m = read_log(summary["log"]).d_sep_m
    assert sep.size > 100 and sep.min() >= d_sep_m, f"true separation {sep.min():.3f} m"
    # Passing on their own left = starboard to starboard: at the closest approach vehicle 2 is
    # on vehicle 1's right (and so 1 on 2's right). Relative, so a GPS vehicle's position error
    # (PX4 SIH: 0.4-1.2 m off its truth, measured) does not decide it.
    closest = int(np.argmin(sep))
    p1, p2 = tracks[0][both][flying][closest, :2], other[flying][closest, :2]
    starts = [np.asarray(v.start_ne_m, float) for v in mission.vehicles]
    side_m = float(left_offsets_m((p2 - p1 + starts[0])[None], starts[0], starts[1])[0])
    assert side_m < -0.5, f"vehicle 2 was {side_m:.2f} m to vehicle 1's left at the closest pass"
    return (f"true min separation {sep.min():.3f} m for d_sep {d_sep_m:g} m (vehicle 2 "
            f"{-side_m:.2f} m to vehicle 1's right); daemon's {summary['min_separation_m']:.3f} m; "
            f"mission {summary['duration_s']} s")
