"""The barrier maneuver in lockstep on the quadrotor model: thesis scenarios, hovering close,
flying through hovering vehicles, and a small seeded random-encounter campaign."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from gcs.checks import params_for_mission
from gcs.core.params import DrcaParams
from gcs.mission import load_mission, parse_mission
from gcs.sim.lockstep import SimOptions, TickSample, run_lockstep
from gcs.studies import campaign

MISSIONS = Path(__file__).resolve().parents[2] / "missions"
THESIS = ["scenario1_head_on", "scenario2_hover_in_path", "scenario3_static_obstacle",
          "scenario4_four_vehicle", "touch_and_go"]
PATHS = ["velocity", "acceleration"]


@pytest.mark.parametrize("name", THESIS)
@pytest.mark.parametrize("path", PATHS)
def test_thesis_scenarios_complete_without_collision(name, path):
    mission = load_mission(MISSIONS / f"{name}.mission")
    params = params_for_mission(mission, {"maneuver": "barrier"})
    summary = run_lockstep(mission, params, options=SimOptions(path=path))
    assert summary.completed, summary.failed
    assert summary.collisions == 0
    assert summary.min_separation_m >= params.d_sep_m


class Track:
    """Observer: positions of every tick while all vehicles are airborne."""

    def __init__(self) -> None:
        self.pos: list[np.ndarray] = []
        self.phase: list[tuple[str, ...]] = []

    def __call__(self, sample: TickSample) -> None:
        if sample.present.all():
            self.pos.append(sample.pos_ned_m[:, :2].copy())
            self.phase.append(sample.phase)


def _fly_text(text: str, maneuver: str, path: str = "velocity") -> tuple[Track, object]:
    mission = parse_mission(text, path="<test>")
    params = params_for_mission(mission, {"maneuver": maneuver})
    track = Track()
    summary = run_lockstep(mission, params, options=SimOptions(path=path, observer=track))
    return track, summary


HOVER_PAIR = """
vehicle 1, start => (0, 0), drca => 1;
vehicle 2, start => (1.5, 0), drca => 1;
takeoff 1, alt => 1; takeoff 2, alt => 1;
barrier;
hover 1, 20; hover 2, 20;
barrier;
"""


@pytest.mark.parametrize("path", PATHS)
def test_two_vehicles_hover_1_5_d_sep_apart_and_hold_within_0_2_m(path):
    track, summary = _fly_text(HOVER_PAIR, "barrier", path)
    assert summary.completed and summary.collisions == 0
    pos = np.array([p for p, ph in zip(track.pos, track.phase, strict=True)
                    if ph == ("hover", "hover")])
    drift = np.linalg.norm(pos - pos[0], axis=2).max()
    assert len(pos) > 900 and drift < 0.2, f"drift {drift:.3f} m"


def test_all_turn_left_cannot_hover_inside_gamma():
    """The thesis's limit (its conclusion) that the barrier maneuver removes."""
    track, _ = _fly_text(HOVER_PAIR, "all_turn_left")
    pos = np.array([p for p, ph in zip(track.pos, track.phase, strict=True)
                    if ph == ("hover", "hover")])
    assert np.linalg.norm(pos - pos[0], axis=2).max() > 1.0


FLY_THROUGH = """
vehicle 1, start => (-1.25, -1.25), drca => 1;
vehicle 2, start => (-1.25,  1.25), drca => 1;
vehicle 3, start => ( 1.25, -1.25), drca => 1;
vehicle 4, start => ( 1.25,  1.25), drca => 1;
vehicle 5, start => (-9, 0), drca => 1;
takeoff 1, alt => 1; takeoff 2, alt => 1; takeoff 3, alt => 1; takeoff 4, alt => 1;
takeoff 5, alt => 1;
barrier;
goto 5, (9, 0), speed => 1.0;
hover 1, 30; hover 2, 30; hover 3, 30; hover 4, 30;
arrive 5, timeout => 60;
barrier;
"""


@pytest.mark.parametrize("path", PATHS)
def test_vehicle_flies_through_a_hovering_group_pushing_them_little(path):
    """A 2 x 2 group 2.5 m apart: the gap between them is wide enough (2.5 m > 2 D), so the
    mover passes through; the hovering vehicles give at most a little way and return."""
    track, summary = _fly_text(FLY_THROUGH, "barrier", path)
    assert summary.completed, summary.failed
    assert summary.collisions == 0
    pos = np.array(track.pos)
    push = np.linalg.norm(pos[:, :4] - pos[0, :4], axis=2)
    assert push.max() < 0.5, f"pushed {push.max():.2f} m"
    assert push[-1].max() < 0.2


def test_small_seeded_campaign_has_no_collision_and_every_vehicle_arrives():
    """The bench/barrier_campaign.py campaign in small: 16 encounters of 2-10 vehicles."""
    rows = campaign.run_campaign(7, 16, 16, DrcaParams(maneuver="barrier"), max_n=10)
    summary = campaign.summarize(rows)
    assert summary["encounters"] == 16 and summary["with_obstacles"] > 0
    assert summary["collisions"] == 0, summary
    assert summary["not_arrived"] == 0, summary


@pytest.mark.parametrize("method", ["drca_barrier", "drca_barrier_acc"])
def test_random_50_every_vehicle_arrives_within_2_t_on_both_paths(method):
    """Issue 12's 2x T point on the set where it failed (velocity path: 0.96 with the bias
    triggered anywhere in gamma, docs/drca.md "Why the bias has a horizon"); ORCA has 1.00."""
    from gcs.studies import compare, encounters

    row = compare.fly(encounters.select(["random_50"])[0], method).row
    assert row["collisions"] == 0 and row["min_separation_m"] >= 1.0, row
    assert row["arrived_2x"] == 1.0, row
