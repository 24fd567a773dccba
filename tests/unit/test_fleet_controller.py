"""The fleet controller of ``serve``, in virtual time: runs on disjoint vehicles, idle hoverers
holding and avoided, operator land, and the whole fleet's DRCA (no clock, no I/O)."""

from __future__ import annotations

import numpy as np
import pytest

from gcs.control.fleet import HOLD, IDLE, FleetController
from gcs.control.tick import Snapshot
from gcs.core.params import DrcaParams
from gcs.mission import parse_mission

DT_S = 0.02
#: vehicle 1 flies straight through where vehicle 3 hovers (0, 0, -1)
THROUGH = """\
vehicle 1, start => (-5, 0);
takeoff 1, alt => 1;
goto 1, (5, 0), speed => 1;
arrive 1, timeout => 40;
land 1;
"""
OTHER = """\
vehicle 2, start => (0, 6);
takeoff 2, alt => 1;
goto 2, (0, 8), speed => 1;
arrive 2, timeout => 20;
land 2;
"""


class IdealFleet:
    """Vehicles that do what they are told at once (velocity setpoints), ground at down 0."""

    def __init__(self, pos_ned_m) -> None:
        self.pos = np.asarray(pos_ned_m, float)
        self.vel = np.zeros_like(self.pos)

    def snap(self, t_s: float) -> Snapshot:
        n = len(self.pos)
        return Snapshot(t_s, self.pos.copy(), self.vel.copy(), -self.pos[:, 2] < 0.03,
                        np.ones(n, bool))

    def apply(self, out) -> None:
        vel = np.where(out.send[:, None], out.command.setpoint_vel_ned_m_s, 0.0)
        self.vel = vel
        self.pos = self.pos + vel * DT_S
        self.pos[:, 2] = np.minimum(self.pos[:, 2], 0.0)


def _fly(fleet: FleetController, world: IdealFleet, t0_s: float, seconds: float):
    outs, t = [], t0_s
    for k in range(int(seconds / DT_S)):
        t = t0_s + k * DT_S
        out = fleet.step(world.snap(t))
        world.apply(out)
        outs.append(out)
    return outs, t + DT_S


def _min_sep_m(outs) -> float:
    best = np.inf
    for out in outs:
        p = out.pos_ned_m[out.present][:, :2]
        if len(p) > 1:
            d = np.linalg.norm(p[:, None] - p[None], axis=2)
            best = min(best, d[np.triu_indices(len(p), 1)].min())
    return float(best)


def test_an_idle_hoverer_holds_while_a_run_flies_around_it_and_the_run_completes():
    params = DrcaParams()
    fleet = FleetController([1, 2, 3], params)
    world = IdealFleet([[-5, 0, 0], [0, 6, 0], [0, 0, -1.0]])
    run = fleet.start_run("a", parse_mission(THROUGH, "through.mission"))
    outs, t = _fly(fleet, world, 0.0, 30.0)
    assert run.outcome.done and run.outcome.completed, run.outcome
    assert _min_sep_m(outs) >= params.d_sep_m - 0.05
    assert fleet.mode[2] == HOLD                        # airborne with no run: it holds
    assert np.linalg.norm(world.pos[2, :2]) < 1.5       # pushed aside at most, then back
    # vehicle 1 landed at the far end
    assert np.linalg.norm(world.pos[0, :2] - [5, 0]) < 1.0 and world.pos[0, 2] > -0.05
    ended = fleet.finish_run("a", None)
    assert ended.outcome.completed and 1 not in fleet.run_of
    _fly(fleet, world, t, 5.0)
    assert np.linalg.norm(world.pos[2, :2]) < 0.3       # the hoverer returned to its hold


def test_runs_on_disjoint_vehicles_fly_at_once_and_a_busy_vehicle_is_refused():
    fleet = FleetController([1, 2, 3], DrcaParams())
    world = IdealFleet([[-5, 0, 0], [0, 6, 0], [0, -6, 0]])
    a = fleet.start_run("a", parse_mission(THROUGH, "through.mission"))
    with pytest.raises(ValueError, match="vehicle"):
        fleet.start_run("again", parse_mission(THROUGH, "through.mission"))
    b = fleet.start_run("b", parse_mission(OTHER, "other.mission"))
    outs, _ = _fly(fleet, world, 0.0, 30.0)
    assert a.outcome.completed and b.outcome.completed
    assert outs[-1].phase[2] == "ground" and fleet.mode[2] == IDLE   # never asked to fly


def test_operator_land_descends_in_place_then_asks_for_the_disarm():
    fleet = FleetController([1], DrcaParams())
    world = IdealFleet([[2.0, 3.0, -1.0]])
    outs, t = _fly(fleet, world, 0.0, 0.5)
    assert outs[-1].phase == ("hover",)
    fleet.land(0)
    outs, _ = _fly(fleet, world, t, 4.0)
    assert outs[0].command.vel_des_ned_m_s[0, 2] > 0.4          # descending from the next tick
    assert [a for o in outs for a in o.actions] == [(0, "disarm")]
    np.testing.assert_allclose(world.pos[0], [2.0, 3.0, 0.0], atol=0.05)


def test_a_vehicle_abandoned_by_its_run_holds_and_the_run_cannot_complete():
    fleet = FleetController([1, 2], DrcaParams())
    world = IdealFleet([[-5, 0, 0], [0, 6, 0]])
    run = fleet.start_run("a", parse_mission(THROUGH, "through.mission"))
    _, t = _fly(fleet, world, 0.0, 4.0)
    fleet.abandon(1, "link lost")
    assert fleet.mode[0] == HOLD and 1 not in fleet.run_of
    where = world.pos[0].copy()
    _fly(fleet, world, t, 3.0)
    np.testing.assert_allclose(world.pos[0], where, atol=0.1)
    assert run.outcome.abandoned == {1: "link lost"}


def test_a_drca_0_vehicle_of_a_run_does_not_avoid_while_in_it_and_does_again_after():
    fleet = FleetController([1, 2], DrcaParams())
    blind = THROUGH.replace("start => (-5, 0);", "start => (-5, 0), drca => 0;")
    fleet.start_run("a", parse_mission(blind, "blind.mission"))
    assert fleet.active.tolist() == [False, True]
    fleet.finish_run("a", "aborted")
    assert fleet.active.tolist() == [True, True] and fleet.mode[0] == HOLD


def test_a_snapshot_the_caller_sanitized_steps_as_the_raw_one():
    """The daemon sanitizes once (it needs finite rows before the step) and passes ``known``;
    the step must then decide exactly what it decides on the raw snapshot, never-seen row
    included (it stays on its pad, not present, unguided)."""
    fleets = [FleetController([1, 2, 3], DrcaParams()) for _ in range(2)]
    for fleet in fleets:
        fleet.start_run("a", parse_mission(THROUGH, "through.mission"))
    world = IdealFleet([[-5, 0, 0], [0, 6, -1.0], [np.nan, np.nan, np.nan]])
    world.vel[2] = np.nan
    for k in range(150):
        raw = world.snap(k * DT_S)
        pos, vel, known = fleets[1].sanitize(raw.pos_ned_m, raw.vel_ned_m_s)
        assert not known[2] and np.isfinite(pos).all()
        a = fleets[0].step(raw)
        b = fleets[1].step(Snapshot(raw.t_s, pos, vel, raw.on_ground, raw.fresh, known=known))
        np.testing.assert_array_equal(a.command.setpoint_vel_ned_m_s,
                                      b.command.setpoint_vel_ned_m_s)
        np.testing.assert_array_equal(a.present, b.present)
        assert a.phase == b.phase and a.actions == b.actions and not b.present[2]
        world.apply(a)
        world.pos[2] = world.vel[2] = np.nan
