"""The thesis's scenarios, flown in lockstep on the quadrotor model (Melander 2010, ch. 4 and 6)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from gcs.checks import params_for_mission
from gcs.log.flightlog import read_log
from gcs.mission import load_mission
from gcs.sim.lockstep import SimOptions, run_lockstep

MISSIONS = Path(__file__).resolve().parents[2] / "missions"
ALL = ["scenario1_head_on", "scenario2_hover_in_path", "scenario3_static_obstacle",
       "scenario4_four_vehicle", "touch_and_go"]

LEFT_NE = np.array([[0.0, 1.0], [-1.0, 0.0]])  # counter-clockwise seen from above, (north, east)


def fly(name: str, tmp_path: Path, options: SimOptions | None = None, **overrides):
    mission = load_mission(MISSIONS / f"{name}.mission")
    params = params_for_mission(mission, overrides)
    log_path = tmp_path / f"{name}.mcap"
    summary = run_lockstep(mission, params, options=options, log_path=log_path)
    return summary, read_log(log_path)


@pytest.mark.parametrize("name", ALL)
@pytest.mark.parametrize("path", ["velocity", "acceleration"])
def test_scenario_completes_without_collision(name, path, tmp_path):
    summary, log = fly(name, tmp_path, SimOptions(path=path))
    assert summary.completed, summary.failed
    assert summary.collisions == 0
    assert summary.min_margin_m > 0
    assert log.t_s[-1] == pytest.approx(summary.duration_s)
    # the log agrees with the summary: recompute the minimum airborne separation from it
    pos, present = log.fields["pos_ned_m"][..., :2], log.fields["present"] > 0.5
    n = pos.shape[1]
    seps = [np.linalg.norm(pos[:, i] - pos[:, j], axis=1)[present[:, i] & present[:, j]]
            for i in range(n) for j in range(i + 1, n)]
    assert min(s.min() for s in seps if s.size) == pytest.approx(summary.min_separation_m)


def test_no_avoidance_baseline_collides(tmp_path):
    """The encounters are real: with DRCA off, scenarios 1 and 4 collide."""
    for name in ("scenario1_head_on", "scenario4_four_vehicle"):
        summary, _ = fly(name, tmp_path, SimOptions(method="none"))
        assert summary.collisions > 0, name


def _lateral_offset_at_closest(log, i: int, j: int) -> tuple[float, np.ndarray]:
    """Vehicle i's offset to the left of its straight start->end line, at closest approach to j."""
    pos = log.fields["pos_ned_m"][..., :2]
    present = (log.fields["present"][:, i] > 0.5) & (log.fields["present"][:, j] > 0.5)
    dist = np.where(present, np.linalg.norm(pos[:, i] - pos[:, j], axis=1), np.inf)
    k = int(np.argmin(dist))
    start, end = pos[0, i], pos[-1, i]
    direction = (end - start) / np.linalg.norm(end - start)
    left = LEFT_NE @ direction
    return float((pos[k, i] - start) @ left), pos[k, j] - pos[k, i]


@pytest.mark.parametrize(("turn", "sign"), [("left", 1.0), ("right", -1.0)])
def test_head_on_each_vehicle_deviates_to_its_own_turn_side(turn, sign, tmp_path):
    _, log = fly("scenario1_head_on", tmp_path, turn=turn)
    for i, j in ((0, 1), (1, 0)):
        offset, _ = _lateral_offset_at_closest(log, i, j)
        assert sign * offset > 0.2, f"vehicle {i + 1} offset {offset:+.2f} m (turn {turn})"


@pytest.mark.parametrize(("turn", "obstacle_side"), [("left", "right"), ("right", "left")])
def test_static_obstacle_is_left_on_the_other_side(turn, obstacle_side, tmp_path):
    _, log = fly("scenario3_static_obstacle", tmp_path, turn=turn)
    mover, obstacle = 1, 0
    offset, rel = _lateral_offset_at_closest(log, mover, obstacle)
    pos = log.fields["pos_ned_m"][..., :2]
    direction = pos[-1, mover] - pos[0, mover]
    right = -(LEFT_NE @ (direction / np.linalg.norm(direction)))
    side = "right" if rel @ right > 0 else "left"
    assert side == obstacle_side, f"obstacle on the {side} (turn {turn}, offset {offset:+.2f})"


def test_hovering_drca_vehicle_moves_out_of_the_way(tmp_path):
    """Scenario 2: the hovering vehicle runs DRCA and cooperates; in scenario 3 it cannot."""
    def hover_displacement(name: str) -> float:
        _, log = fly(name, tmp_path)
        pos = log.fields["pos_ned_m"][:, 0, :2]
        present = log.fields["present"][:, 0] > 0.5
        return float(np.linalg.norm(pos[present] - pos[present][0], axis=1).max())

    assert hover_displacement("scenario2_hover_in_path") > 0.3
    assert hover_displacement("scenario3_static_obstacle") < 0.05


def test_lockstep_is_deterministic(tmp_path):
    a, log_a = fly("scenario4_four_vehicle", tmp_path / "a")
    b, log_b = fly("scenario4_four_vehicle", tmp_path / "b")
    wall_clock = {"log": None, "compute_ms_mean": None, "compute_ms_median": None,
                  "compute_ms_p99": None}  # the avoidance call's wall time is not deterministic
    assert a.to_json() | wall_clock == b.to_json() | wall_clock
    np.testing.assert_array_equal(log_a.fields["pos_ned_m"], log_b.fields["pos_ned_m"])
