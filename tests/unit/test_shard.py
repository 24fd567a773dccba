"""Sharding without a network (docs/sharding.md): the states wire format, the remote-vehicle
table and its gate, and two fleet controllers, each blind to the other's vehicles but through
the exchanged states, in virtual time."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gcs.control.fleet import FleetController
from gcs.control.tick import Snapshot
from gcs.core.params import DrcaParams
from gcs.core.remote_fleet import FUTURE_TOLERANCE_S, Obstacles, RemoteFleet, nearest_m
from gcs.io.shard import FLAG_COOPERATING, HEADER, RECORD, WireError, decode, encode, shard_of
from gcs.mission import parse_mission
from gcs.settings import DAEMON_DRCA

DT_S = 0.02
NOW = 1.8e9


def _one(sys_id=1, pos=(0.0, 0.0, -1.0), vel=(1.0, 0.0, 0.0), vel_des=(1.0, 0.0, 0.0),
         d_sep=1.0, t=NOW, coop=True):
    return (np.array([sys_id]), np.array([pos]), np.array([vel]), np.array([vel_des]),
            np.array([d_sep]), np.array([t]), np.array([coop]))


def _obstacles(pos, vel=None, d_sep=None) -> Obstacles:
    """Cooperating remote vehicles of shard "b" (ids 1..M), sampled now."""
    pos = np.asarray(pos, float)
    m = len(pos)
    vel = np.zeros((m, 3)) if vel is None else np.asarray(vel, float)
    return Obstacles(pos, vel, vel.copy(), np.ones(m) if d_sep is None else d_sep, np.zeros(m),
                     np.ones(m, bool), np.full(m, "b"), np.arange(1, m + 1), "a")


def test_states_round_trip_and_a_wrong_message_is_refused_whole():
    ids, pos, vel, vel_des, d_sep, t, coop = _one(vel_des=(0.5, -0.5, 0.0))
    payload = encode(ids, pos, vel, vel_des, d_sep, t, coop, NOW)
    assert len(payload) == HEADER.size + RECORD.itemsize
    states = decode(payload)
    assert states.stamp_unix_s == NOW and states.records["sys_id"].tolist() == [1]
    np.testing.assert_array_equal(states.records["pos_ned_m"], pos)
    np.testing.assert_array_equal(states.records["vel_des_ned_m_s"], vel_des)
    assert states.records["flags"].tolist() == [FLAG_COOPERATING]
    with pytest.raises(WireError, match="records need"):
        decode(payload[:-1])
    with pytest.raises(WireError, match="magic"):
        decode(b"XXXX" + payload[4:])
    with pytest.raises(WireError, match="header"):
        decode(payload[:3])
    assert shard_of("lab", "drca/lab/shard/b/states") == "b"
    assert shard_of("lab", "drca/other/shard/b/states") is None
    assert shard_of("lab", "drca/lab/shard/b/c/states") is None


@settings(max_examples=300, deadline=None)
@given(st.binary(max_size=4 * RECORD.itemsize + HEADER.size))
def test_any_bytes_decode_or_raise_wire_error_and_the_table_keeps_only_plausible_samples(data):
    try:
        states = decode(data)
    except WireError:
        return
    remote = RemoteFleet()
    r = states.records
    remote.update("b", r["sys_id"], r["pos_ned_m"], r["vel_ned_m_s"], r["vel_des_ned_m_s"],
                  r["d_sep_m"], r["t_unix_s"], r["flags"] & FLAG_COOPERATING > 0, NOW)
    obs = remote.obstacles(NOW)
    assert np.isfinite(obs.pos_ned_m).all() and np.isfinite(obs.d_sep_m).all()
    assert (obs.age_s >= 0).all() and remote.stats.samples + remote.stats.rejected_samples \
        == len(r)


@pytest.mark.parametrize(("field", "value"), [
    ("pos", (np.nan, 0.0, -1.0)), ("pos", (5000.0, 0.0, -1.0)), ("vel", (100.0, 0.0, 0.0)),
    ("vel_des", (0.0, np.nan, 0.0)), ("vel_des", (0.0, 100.0, 0.0)),
    ("d_sep", -1.0), ("d_sep", np.inf), ("t", NOW + FUTURE_TOLERANCE_S + 1.0)])
def test_a_refused_sample_costs_that_sample_only(field, value):
    remote = RemoteFleet()
    remote.update("b", *_one(), now_unix_s=NOW)
    bad = {"sys_id": 1, "pos": (0.0, 0.0, -1.0), "vel": (1.0, 0.0, 0.0),
           "vel_des": (1.0, 0.0, 0.0), "d_sep": 1.0, "t": NOW + 0.1, field: value}
    assert remote.update("b", *_one(**bad), now_unix_s=NOW + 0.1) == 0
    assert remote.stats.rejected_samples == 1
    np.testing.assert_array_equal(remote.obstacles(NOW + 0.1).pos_ned_m, [[0.0, 0.0, -1.0]])


def test_separation_grows_with_the_samples_age_and_a_silent_vehicle_is_forgotten():
    remote = RemoteFleet(forget_s=5.0, uncertainty_cap_m=2.0)
    remote.update("b", *_one(vel=(1.0, 0.0, 0.0), d_sep=1.0, t=NOW), now_unix_s=NOW)
    remote.update("c", *_one(sys_id=1, pos=(9.0, 0.0, -1.0), vel=(0.0, 0.0, 0.0), t=NOW),
                  now_unix_s=NOW)
    obs = remote.obstacles(NOW + 0.5)
    np.testing.assert_allclose(obs.d_sep_m, [1.0 + 2 * 0.5, 1.0])     # moving: grown; still: not
    np.testing.assert_allclose(remote.obstacles(NOW + 4.0).d_sep_m, [1.0 + 2 * 2.0, 1.0])
    assert len(remote.obstacles(NOW + 5.5)) == 0 and remote.stats.forgotten == 2


def test_an_out_of_order_sample_is_ignored_and_two_shards_reuse_a_system_id():
    remote = RemoteFleet()
    remote.update("b", *_one(pos=(1.0, 0.0, -1.0), t=NOW), now_unix_s=NOW)
    remote.update("b", *_one(pos=(2.0, 0.0, -1.0), t=NOW - 0.1), now_unix_s=NOW)
    remote.update("c", *_one(pos=(3.0, 0.0, -1.0), t=NOW), now_unix_s=NOW)
    assert remote.stats.old_samples == 1 and len(remote) == 2
    np.testing.assert_allclose(sorted(remote.obstacles(NOW).pos_ned_m[:, 0]), [1.0, 3.0])


# ---- two shards in virtual time -----------------------------------------------------------
HEAD_ON = """\
vehicle 1, start => ({x0}, {y});
takeoff 1, alt => 1;
goto 1, ({x1}, {y}), speed => 1;
arrive 1, timeout => 40;
land 1;
"""


class Shard:
    """One shard: a controller over its one vehicle, flown ideally (it does what it is told)."""

    def __init__(self, mission: str, params: DrcaParams) -> None:
        m = parse_mission(mission, "m.mission")
        self.fleet = FleetController([1], params)
        self.fleet.start_run("m", m)
        self.pos = np.array([[*m.vehicles[0].start_ne_m, 0.0]])
        self.vel = np.zeros((1, 3))
        self.remote = RemoteFleet()

    def step(self, t_s: float, obstacles: Obstacles | None) -> None:
        out = self.fleet.step(Snapshot(t_s, self.pos.copy(), self.vel.copy(),
                                       -self.pos[:, 2] < 0.03, np.ones(1, bool),
                                       obstacles=obstacles))
        assert out.command.setpoint_vel_ned_m_s.shape == (1, 3)      # its own rows only
        self.vel = out.command.setpoint_vel_ned_m_s.copy()
        self.pos = self.pos + self.vel * DT_S
        self.pos[:, 2] = np.minimum(self.pos[:, 2], 0.0)


def _fly_two(params: DrcaParams, exchange: bool) -> float:
    """Vehicle 1 of shard a and vehicle 1 of shard b head-on across the border (east 0, 0.2);
    returns their true minimum horizontal distance while both are airborne."""
    a = Shard(HEAD_ON.format(x0=-6, x1=6, y=0), params)
    b = Shard(HEAD_ON.format(x0=6, x1=-6, y=0.2), params)
    best = np.inf
    for k in range(int(30 / DT_S)):
        t, unix = k * DT_S, NOW + k * DT_S
        if exchange:               # each publishes its state; each avoids the other's last one
            for me, other in ((a, b), (b, a)):
                me.remote.update("other", np.array([1]), other.pos, other.vel, other.vel,
                                 np.array([params.d_sep_m]), np.array([unix]),
                                 np.array([True]), unix)
        a_obs = a.remote.obstacles(unix) if exchange else None
        b_obs = b.remote.obstacles(unix) if exchange else None
        a.step(t, a_obs)
        b.step(t, b_obs)
        if -a.pos[0, 2] > 0.5 and -b.pos[0, 2] > 0.5:
            best = min(best, float(np.linalg.norm(a.pos[0, :2] - b.pos[0, :2])))
    return best


@pytest.mark.parametrize("maneuver", ["all_turn_left", "barrier"])
def test_two_shards_keep_d_sep_across_the_border_only_through_the_exchanged_states(maneuver):
    params = DrcaParams(**DAEMON_DRCA) if maneuver == "barrier" else DrcaParams()
    blind = _fly_two(params, exchange=False)
    assert blind < 0.3                              # each blind to the other: they meet
    shared = _fly_two(params, exchange=True)
    assert shared >= params.d_sep_m - 0.05, shared


def test_a_grounded_remote_vehicle_is_not_avoided():
    params = DrcaParams()
    fleet = FleetController([1], params)
    fleet.hold(0)
    grounded, flying = _obstacles([[0.5, 0.0, 0.0]]), _obstacles([[0.5, 0.0, -1.0]])
    here = np.array([[0.0, 0.0, -1.0]])
    for obs, in_bound in ((grounded, False), (flying, True)):
        out = fleet.step(Snapshot(0.0, here, np.zeros((1, 3)), np.zeros(1, bool),
                                  np.ones(1, bool), obstacles=obs))
        assert bool(out.command.drca.in_bound[0]) is in_bound
        assert fleet.metrics.collisions == 0           # obstacles are in no metric of ours


@settings(max_examples=100, deadline=None)
@given(st.integers(1, 12), st.integers(1, 12), st.integers(0, 2**32 - 1))
def test_nearest_border_distance_is_the_brute_force_minimum(n, m, seed):
    rng = np.random.default_rng(seed)
    own = rng.uniform(-1000, 1000, (n, 3))
    other = own[rng.integers(0, n, m)] + rng.normal(0, 0.5, (m, 3))   # some of them close
    present, other_present = rng.random(n) < 0.8, rng.random(m) < 0.8
    obs = _obstacles(other)
    brute = [np.linalg.norm(a[:2] - b[:2]) for a in own[present] for b in other[other_present]]
    got = nearest_m(own, present, obs, other_present)
    assert got == np.inf if not brute else abs(got - min(brute)) < 1e-6


def test_a_blocked_border_pair_yields_in_one_order_in_both_shards():
    """Two vehicles of shards a and b want to fly through each other and stand blocked, 1.3 m
    apart. Each shard sees its own vehicle as row 0 and the other's as row 1; deadlock
    breaking must still pick the same one to back off in both (with the row index as the
    order, both backed off, then both came back: a limit cycle at the border)."""
    params = DrcaParams(**DAEMON_DRCA)
    here, there = np.array([0.0, 0.0, -1.0]), np.array([0.0, 1.3, -1.0])
    backs_off = {}
    for me, other, pos, heading in (("a", "b", (here, there), 1.0),
                                    ("b", "a", (there, here), -1.0)):
        fleet = FleetController([1], params)
        want = np.array([[0.0, heading, 0.0]])                 # v_d: through the other
        obs = Obstacles(pos[1][None, :], np.zeros((1, 3)), -want, np.ones(1), np.zeros(1),
                        np.ones(1, bool), np.array([other]), np.array([1]), me)
        out = fleet._avoid_with(obs, pos[0][None, :], np.zeros((1, 3)), want,
                                np.ones(1, bool), None)
        u = out.drca.u_ne_m_s2[0]
        backs_off[me] = bool(u[1] * heading < -0.5)          # accelerating away from the other
    assert sorted(backs_off.values()) == [False, True], backs_off
