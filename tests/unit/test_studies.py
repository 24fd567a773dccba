"""Study pieces without flying: metrics on hand-made tracks, encounters, sweep grammar."""

from __future__ import annotations

import numpy as np
import pytest

from gcs.errors import ConfigError, GcsError
from gcs.studies import encounters as enc
from gcs.studies.metrics import ARRIVE_RADIUS_M, Goals, StudyRecorder
from gcs.studies.sweep import parse_axis, parse_values, points

TICK_S = 0.02


def feed(recorder: StudyRecorder, pos: np.ndarray, *, acc: np.ndarray | None = None,
         in_goto: bool = True) -> None:
    """Feed (T, N, 2) positions; velocity by finite differences; acceleration given or zero."""
    vel = np.gradient(pos, TICK_S, axis=0)
    acc = np.zeros_like(pos) if acc is None else acc
    n = pos.shape[1]
    for k in range(pos.shape[0]):
        recorder.update(k * TICK_S, pos[k], vel[k], acc[k], np.ones(n, bool),
                        np.full(n, in_goto))


def one_goal(goal=(10.0, 0.0), speed=1.0) -> Goals:
    return Goals(np.array([goal], float), np.array([speed]))


def test_straight_flight_arrives_with_no_extra_path_or_deviation():
    t = np.arange(0, 12.0, TICK_S)
    pos = np.stack([np.minimum(t * 1.0, 10.0), np.zeros_like(t)], axis=1)[:, None, :]
    rec = StudyRecorder(one_goal(), TICK_S)
    feed(rec, pos)
    m = rec.result()
    assert m["arrived_2x"] == m["arrived_6x"] == 1.0
    assert m["deadlocks"] == 0
    assert m["extra_path"] == pytest.approx(0.0, abs=0.01)
    assert m["time_ratio"] == pytest.approx((10.0 - ARRIVE_RADIUS_M) / 10.0, abs=0.01)
    assert m["lateral_left_m"] == m["lateral_right_m"] == 0.0
    assert m["reversals"] == 0.0


def test_detour_to_the_left_is_measured_as_left_deviation_and_extra_path():
    # north-bound line; a triangular detour 2 m to the west (left of north, seen from above)
    t = np.arange(0, 14.0, TICK_S)
    north = np.minimum(t, 10.0)
    west = 2.0 * (1.0 - np.abs(north - 5.0) / 5.0)
    pos = np.stack([north, -west], axis=1)[:, None, :]
    rec = StudyRecorder(one_goal(), TICK_S)
    feed(rec, pos)
    m = rec.result()
    assert m["lateral_left_m"] == pytest.approx(2.0, abs=0.01)
    assert m["lateral_right_m"] == pytest.approx(0.0, abs=1e-9)
    expected = 2 * np.hypot(5.0, 2.0) - ARRIVE_RADIUS_M  # arrival 0.3 m before the goal
    assert m["extra_path"] == pytest.approx(expected / (10.0 - ARRIVE_RADIUS_M) - 1, abs=0.01)


def test_a_vehicle_stopped_short_of_its_goal_is_a_deadlock():
    t = np.arange(0, 20.0, TICK_S)
    pos = np.stack([np.minimum(t, 4.0), np.zeros_like(t)], axis=1)[:, None, :]
    rec = StudyRecorder(one_goal(), TICK_S)
    feed(rec, pos)
    m = rec.result()
    assert m["arrived_6x"] == 0.0 and m["deadlocks"] == 1
    assert np.isnan(m["extra_path"]) and np.isnan(m["time_ratio"])


def test_arrival_after_twice_the_straight_line_time_counts_only_for_6x():
    t = np.arange(0, 40.0, TICK_S)
    pos = np.stack([np.minimum(t * 0.3, 10.0), np.zeros_like(t)], axis=1)[:, None, :]
    rec = StudyRecorder(one_goal(), TICK_S)
    feed(rec, pos)
    m = rec.result()
    assert m["arrived_2x"] == 0.0 and m["arrived_6x"] == 1.0


def test_effort_integrates_acceleration_magnitude_and_reversals_count_sign_flips():
    t = np.arange(0, 4.0, TICK_S)
    pos = np.stack([np.zeros_like(t), np.zeros_like(t)], axis=1)[:, None, :]
    acc = np.zeros_like(pos)
    acc[:, 0, 1] = np.where(t < 2.0, 1.0, -1.0)  # east, i.e. across a north-bound line
    rec = StudyRecorder(one_goal(), TICK_S)
    feed(rec, pos, acc=acc)
    m = rec.result()
    assert m["effort_m_s"] == pytest.approx(4.0, rel=0.01)
    assert m["reversals"] == 1.0


def test_vehicles_without_goal_count_for_effort_only():
    goals = Goals(np.array([[10.0, 0.0], [np.nan, np.nan]]), np.array([1.0, np.nan]))
    t = np.arange(0, 12.0, TICK_S)
    pos = np.zeros((len(t), 2, 2))
    pos[:, 0, 0] = np.minimum(t, 10.0)
    rec = StudyRecorder(goals, TICK_S)
    feed(rec, pos)
    m = rec.result()
    assert m["arrived_6x"] == 1.0 and m["deadlocks"] == 0


def test_generated_encounters_are_reproducible_and_seeded():
    a = enc.select(["random_20", "circle_10"], seed=5)
    b = enc.select(["random_20", "circle_10"], seed=5)
    c = enc.select(["random_20"], seed=6)
    assert [e.text for e in a] == [e.text for e in b]
    assert a[0].text != c[0].text
    assert all(e.seed == 5 for e in a)


def _starts_goals(e: enc.Encounter) -> tuple[np.ndarray, np.ndarray]:
    starts = np.array([v.start_ne_m for v in e.mission.vehicles])
    goals = np.array([(c.north_m, c.east_m) for v in e.mission.vehicles
                      for c in e.mission.commands_for(v.sys_id) if c.kind == "goto"])
    return starts, goals


def _min_pair_m(pts: np.ndarray) -> float:
    d = np.linalg.norm(pts[:, None] - pts[None], axis=-1)
    return float(d[~np.eye(len(pts), dtype=bool)].min())


@pytest.mark.parametrize("name", ["random_20", "random_50"])
def test_random_starts_and_goals_are_two_d_sep_apart(name):
    starts, goals = _starts_goals(enc.select([name])[0])
    assert _min_pair_m(starts) >= 2.0 and _min_pair_m(goals) >= 2.0


def test_dense_circle_has_bench_spacing_and_spaced_set_starts_beyond_gamma():
    starts, goals = _starts_goals(enc.select(["circle_100"])[0])
    assert 1.3 < _min_pair_m(starts) < 1.6  # 1.5 m, each start jittered by up to 5 %
    np.testing.assert_allclose(goals, -starts, atol=1e-3)
    for e in enc.select(["spaced"]):
        assert _min_pair_m(_starts_goals(e)[0]) > 6.0, e.name


def test_study_timeouts_cover_six_times_the_longest_trip():
    mission = enc.select(["scenario4_four_vehicle"])[0].mission
    times = enc.straight_line_times_s(mission)
    arrives = [s.command for s in mission.plan if getattr(s, "command", None) is not None
               and s.command.kind == "arrive"]
    assert min(a.timeout_s for a in arrives) >= 6 * max(times.values()) - max(times.values())


def test_unknown_set_is_an_error_naming_the_known_ones():
    with pytest.raises(GcsError, match="circle"):
        enc.select(["circles"])


def test_ranges_include_their_stop():
    assert len(parse_values("0:3:0.2")) == 16
    assert parse_values("0.2:1.6:0.2")[-1] == pytest.approx(1.6)
    assert parse_values("0.5,1,2") == (0.5, 1.0, 2.0)
    with pytest.raises(ConfigError):
        parse_values("1:0:0.1")


def test_axis_aliases_map_to_param_fields_and_grids_are_products():
    assert parse_axis("eps=0.2:0.4:0.1").key == "eps_m_s"
    assert parse_axis("u_max=4,5").key == "u_max_m_s2"
    assert parse_axis("delay=0:1:0.2").key == "command_delay_s"
    grid = points([parse_axis("eps=0.2,0.4"), parse_axis("dt=0.05,0.1,0.2")])
    assert len(grid) == 6 and grid[0] == {"eps_m_s": 0.2, "dt_s": 0.05}
    with pytest.raises(ConfigError, match="unknown"):
        parse_axis("epsilon=1")
    with pytest.raises(ConfigError, match="two"):
        points([parse_axis("eps=1"), parse_axis("dt=1"), parse_axis("gamma=6")])


@pytest.mark.parametrize(("side", "wrong"), [(-1.0, 0), (1.0, 1)])
def test_passing_side_and_reaction_range(side, wrong):
    """Mover north-bound past an obstacle at (5, 0); side -1 detours west (to its left)."""
    goals = Goals(np.array([[10.0, 0.0], [np.nan, np.nan]]), np.array([1.0, np.nan]))
    t = np.arange(0, 14.0, TICK_S)
    north = np.minimum(t, 10.0)
    pos = np.zeros((len(t), 2, 2))
    pos[:, 0, 0] = north
    pos[:, 0, 1] = side * 2.0 * (1.0 - np.abs(north - 5.0) / 5.0)
    pos[:, 1] = (5.0, 0.0)
    rec = StudyRecorder(goals, TICK_S, radius_m=6.0)
    feed(rec, pos)
    m = rec.result()
    assert m["wrong_side"] == wrong
    assert m["reaction_range_m"] == pytest.approx(4.75, abs=0.05)
