"""The one controller step: what it decides from a snapshot, in virtual time (no clock, no I/O)."""

from __future__ import annotations

import numpy as np

from gcs.control.controller import Controller
from gcs.control.tick import Snapshot
from gcs.core.params import DrcaParams
from gcs.mission import load_mission

HEAD_ON = """\
vehicle 1, start => (-5, 0);
vehicle 2, start => (5, 0.2);
takeoff 1, alt => 1; takeoff 2, alt => 1;
barrier;
goto 1, (5, 0), speed => 1; goto 2, (-5, 0.2), speed => 1;
arrive 1, timeout => 60; arrive 2, timeout => 60;
barrier;
land 1; land 2;
"""


def _controller(tmp_path, text=HEAD_ON) -> Controller:
    path = tmp_path / "m.mission"
    path.write_text(text)
    return Controller(load_mission(path), DrcaParams())


def _snap(t_s, pos, vel=None, on_ground=None, fresh=None, excluded=None) -> Snapshot:
    pos = np.asarray(pos, float)
    n = len(pos)
    vel = np.zeros((n, 3)) if vel is None else np.asarray(vel, float)
    ground = (-pos[:, 2] < 0.05) if on_ground is None else np.asarray(on_ground)
    return Snapshot(t_s, pos, vel, ground, np.ones(n, bool) if fresh is None else fresh,
                    excluded=excluded)


def test_before_the_start_every_vehicle_is_held_and_nothing_is_asked(tmp_path):
    c = _controller(tmp_path)
    out = c.step(_snap(0.0, [[-5, 0, 0], [5, 0.2, 0]]))
    assert out.actions == () and out.phase == ("ground", "ground")
    np.testing.assert_array_equal(out.command.vel_des_ned_m_s, 0.0)
    assert out.send.all() and out.sane.all() and not out.done


def test_the_mission_arms_and_climbs_then_reports_actions_as_events(tmp_path):
    c = _controller(tmp_path)
    c.start()
    out = c.step(_snap(0.0, [[-5, 0, 0], [5, 0.2, 0]]))
    assert out.actions == ((0, "arm"), (0, "takeoff"), (1, "arm"), (1, "takeoff"))
    assert [k for k, _ in out.events] == ["arm", "takeoff", "arm", "takeoff"]
    assert (out.command.vel_des_ned_m_s[:, 2] < 0).all()          # climbing (NED down < 0)


def test_a_never_seen_vehicle_sits_on_its_pad_and_gets_no_setpoint(tmp_path):
    c = _controller(tmp_path)
    c.start()
    pos = np.array([[-5, 0, -1.0], [np.nan, np.nan, np.nan]])
    out = c.step(_snap(0.0, pos, fresh=np.array([True, False]), on_ground=[False, True]))
    np.testing.assert_array_equal(out.pos_ned_m[1], [5, 0.2, 0.0])
    assert out.send.tolist() == [True, False] and not out.present[1]
    assert np.isfinite(out.command.setpoint_vel_ned_m_s).all()


def test_a_close_pair_is_an_event_once_and_counted_in_the_metrics(tmp_path):
    c = _controller(tmp_path)
    close = [[0, 0, -1.0], [0.3, 0.0, -1.0]]
    ticks = [c.step(_snap(t, close)) for t in (0.0, 0.02)]
    assert c.metrics.collisions == 0                  # the setpoints leave before the metrics
    kinds = [[k for k, _ in tick.events + c.account(tick)] for tick in ticks]
    assert kinds[0].count("separation_below_d_sep") == 1
    assert "separation_below_d_sep" not in kinds[1]
    assert c.metrics.collisions == 1 and c.metrics.min_separation_m < 0.31


def test_an_abandoned_vehicle_leaves_the_run_which_then_cannot_complete(tmp_path):
    c = _controller(tmp_path, "vehicle 1, start => (0, 0);\nvehicle 2, start => (9, 0);\n"
                              "takeoff 1, alt => 1;\ntakeoff 2, alt => 1;\nland 1;\n")
    c.start()
    c.abandon(2, "link lost")
    t, z = 0.0, 0.0
    for _ in range(2000):
        ground = z > -0.01 and t > 1.0
        out = c.step(_snap(t, [[0, 0, z], [9, 0, 0]], on_ground=[ground, True],
                           excluded=np.array([False, True])))
        assert not out.send[1] and out.phase[1] == "ground"      # the daemon excludes it
        assert not any(row == 1 for row, _ in out.actions)       # no takeoff for it
        np.testing.assert_array_equal(out.command.vel_des_ned_m_s[1], 0.0)
        z = min(0.0, z + out.command.vel_des_ned_m_s[0, 2] * 0.02)
        t += 0.02
        if out.done:
            break
    assert c.outcome.done and c.outcome.failure is None
    assert not c.outcome.completed and c.outcome.abandoned == {2: "link lost"}


def test_hold_all_stops_the_mission_guidance(tmp_path):
    c = _controller(tmp_path)
    c.start()
    c.step(_snap(0.0, [[-5, 0, -1.0], [5, 0.2, -1.0]], on_ground=[False, False]))
    c.hold_all = True
    out = c.step(_snap(0.02, [[-5, 0, -1.0], [5, 0.2, -1.0]], on_ground=[False, False]))
    np.testing.assert_array_equal(out.command.vel_des_ned_m_s, 0.0)
    assert out.actions == ()
