"""Pure parts of the daemon: config, velocity estimation, state fusion, velocity monitor."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from drca_common.mocap_wire import encode_frame
from gcs.core.estimation import AlphaBetaFilter, finite_difference
from gcs.core.fleet_state import StateFusion
from gcs.core.monitor import VelocityMonitor
from gcs.core.params import DrcaParams
from gcs.daemon import LoopStats, TimingRing
from gcs.errors import ConfigError
from gcs.io.mocap import MocapTracker
from gcs.settings import DAEMON_DRCA, MocapSettings, load_settings

ROOT = Path(__file__).resolve().parents[2]


def test_example_config_loads():
    s = load_settings(ROOT / "config" / "lab.toml")
    assert s.tick_source is None and s.ticks_on_mocap == (s.mocap.source != "none")
    assert [v.system_id for v in s.vehicles] == [1, 2, 3, 4]
    assert s.drca.geofence is not None and s.drca.rate_hz == 50
    # relative paths resolve against the config file's directory, not the working directory
    assert s.mission == ROOT / "missions" / "scenario4_four_vehicle.mission"
    assert s.log_dir == ROOT / "logs"


_ONE = "[[vehicle]]\nsystem_id = 1\nendpoint = 'udpout:h:1'\n"


def test_a_config_flies_the_barrier_on_px4s_response_unless_its_drca_names_a_maneuver(tmp_path):
    path = tmp_path / "c.toml"

    def drca(text: str):
        path.write_text(text + _ONE)
        return load_settings(path).drca

    default, daemon = DrcaParams(), drca("")
    assert {k: getattr(daemon, k) for k in DAEMON_DRCA} == DAEMON_DRCA
    assert daemon.d_sep_m == default.d_sep_m and daemon.s_max_m_s == default.s_max_m_s
    assert drca("[drca]\nd_sep_m = 1.5\n").gamma_m == DAEMON_DRCA["gamma_m"]
    assert drca("[drca]\ngamma_m = 12.0\n").gamma_m == 12.0
    plain = drca("[drca]\nmaneuver = 'all_turn_left'\n")
    assert plain == dataclasses.replace(default, maneuver="all_turn_left")   # thesis Table 6.1
    with pytest.raises(ConfigError, match=r"c.toml: drca.gamma_m: gamma 9 m must exceed the "
                                          r"barrier's sensing need"):
        drca("[drca]\nd_sep_m = 3.0\n")


@pytest.mark.parametrize(("text", "pattern"), [
    ("[gcs]\nsystem_idd = 3\n", r"gcs.system_idd: unknown key"),
    ("[mocap]\nlisen = 'x'\n", r"mocap.lisen: unknown key"),
    ("[drca]\neps_m_s = 3.0\n[[vehicle]]\nsystem_id = 1\nendpoint = 'udpout:h:1'\n",
     r"drca.eps_m_s: eps 3 m/s must not exceed s_max"),
    ("[[vehicle]]\nsystem_id = 1\nendpoint = 'tcp:h:99999'\n",
     r"vehicle\[1\].endpoint: expected one of udpin:HOST:PORT, .*got 'tcp:h:99999'"),
    ("[[vehicle]]\nsystem_id = 1\nendpoint = 'udpout:h:1'\n[mocap]\nrotation = [[1,1,0],"
     "[0,1,0],[0,0,1]]\n", r"mocap.rotation: must be orthonormal"),
    ("[gcs]\ntick_source = 'vicon'\n[[vehicle]]\nsystem_id = 1\nendpoint = 'udpout:h:1'\n",
     r"gcs.tick_source: must be one of \('mocap', 'clock'\), got 'vicon'"),
    ("[gcs]\nlog_rotate_s = 1\n[[vehicle]]\nsystem_id = 1\nendpoint = 'udpout:h:1'\n",
     r"gcs.log_rotate_s: "),
    ("[shard]\nid = 'a'\n[zenoh]\nenabled = false\n[[vehicle]]\nsystem_id = 1\n"
     "endpoint = 'udpout:h:1'\n", r"shard.id: a shard talks to the others on Zenoh"),
    ("[shard]\nid = 'a'\npeers = ['b', 'a']\n[[vehicle]]\nsystem_id = 1\n"
     "endpoint = 'udpout:h:1'\n", r"shard.peers\[2\]: must be another shard's id"),
    ("[shard]\nid = 'a/b'\n[[vehicle]]\nsystem_id = 1\nendpoint = 'udpout:h:1'\n",
     r"shard.id: must be one key segment"),
    ("[shard]\nid = 'a'\nforget_s = 0\n[[vehicle]]\nsystem_id = 1\nendpoint = 'udpout:h:1'\n",
     r"shard.forget_s: "),
    ("[shard]\npeers = ['b']\n[[vehicle]]\nsystem_id = 1\nendpoint = 'udpout:h:1'\n",
     r"shard.peers: needs shard.id"),
    ("[gcs]\n", r"at least one \[\[vehicle\]\]"),
    ("[gcs\n", r"c.toml: "),
])
def test_bad_config_names_file_key_and_rule(tmp_path, text, pattern):
    path = tmp_path / "c.toml"
    path.write_text(text)
    with pytest.raises(ConfigError, match=pattern) as info:
        load_settings(path)
    assert str(info.value).startswith(str(path))


def test_alpha_beta_beats_finite_differences_with_noise_and_drops():
    rng = np.random.default_rng(7)
    t = np.arange(0, 20, 0.01)
    keep = rng.random(t.size) > 0.1                       # 10 % of frames dropped
    keep[:2] = True
    t = t[keep]
    true_pos = np.stack([np.sin(0.5 * t), 0.3 * t, np.zeros_like(t)], 1)
    true_vel = np.stack([0.5 * np.cos(0.5 * t), np.full_like(t, 0.3), np.zeros_like(t)], 1)
    meas = true_pos + rng.normal(0, 0.002, true_pos.shape)  # 2 mm mocap noise
    filt = AlphaBetaFilter(1)
    est = []
    for tk, z in zip(t, meas, strict=True):
        filt.update(np.array([0]), z[None], tk)
        est.append(filt.vel_m_s[0].copy())
    est = np.array(est)[200:]
    fd = finite_difference(meas, t)[200:]
    err_ab = np.sqrt(np.mean(np.sum((est - true_vel[200:]) ** 2, axis=1)))
    err_fd = np.sqrt(np.mean(np.sum((fd - true_vel[200:]) ** 2, axis=1)))
    assert err_ab < 0.35 * err_fd, (err_ab, err_fd)
    assert err_ab < 0.1


def test_alpha_beta_restarts_after_a_long_gap_and_ignores_repeats():
    filt = AlphaBetaFilter(1)
    filt.update(np.array([0]), np.array([[0.0, 0, 0]]), 0.0)
    filt.update(np.array([0]), np.array([[0.01, 0, 0]]), 0.01)
    v = filt.vel_m_s.copy()
    filt.update(np.array([0]), np.array([[5.0, 0, 0]]), 0.01)        # repeated timestamp
    np.testing.assert_array_equal(filt.vel_m_s, v)
    filt.update(np.array([0]), np.array([[3.0, 0, 0]]), 2.0)         # after 2 s unseen
    np.testing.assert_array_equal(filt.pos_m[0], [3.0, 0, 0])
    np.testing.assert_array_equal(filt.vel_m_s[0], [0, 0, 0])


def _fuse(fusion, now, mocap_age, tel_age, link_up=True):
    n = 1
    return fusion.fuse(now, mocap_pos=np.array([[1.0, 2, -1]]), mocap_vel=np.array([[1.0, 0, 0]]),
                       mocap_age_s=np.array([mocap_age]), mocap_timeout_s=0.1,
                       tel_pos=np.array([[1.5, 2, -1]]), tel_vel=np.array([[0.9, 0, 0]]),
                       tel_age_s=np.array([tel_age]), tel_timeout_s=0.3,
                       link_up=np.array([link_up] * n))


def test_state_fusion_prefers_mocap_then_telemetry_then_last_known():
    f = StateFusion(1, d_sep_m=1.0)
    s = _fuse(f, 0.0, 0.01, 0.05)
    assert s.source == ("mocap",) and s.fresh[0] and s.pos_ned_m[0, 0] == 1.0
    s = _fuse(f, 1.0, 0.5, 0.05)
    assert s.source == ("telemetry",) and s.pos_ned_m[0, 0] == 1.5
    s = _fuse(f, 1.0, 0.5, 0.05, link_up=False)
    assert s.source == ("last_known",) and not s.fresh[0]
    s = _fuse(f, 2.0, 5.0, 5.0)
    assert s.source == ("last_known",)
    np.testing.assert_array_equal(s.pos_ned_m[0], [1.5, 2, -1])       # where it was last seen
    np.testing.assert_array_equal(s.vel_ned_m_s[0], [0, 0, 0])
    assert s.d_sep_m[0] == pytest.approx(1.0 + 2 * 0.9 * 1.0)         # grows with time unseen
    assert _fuse(f, 100.0, 1e9, 1e9).d_sep_m[0] == pytest.approx(1.0 + 2 * 2.0)   # capped
    never = StateFusion(1, 1.0).fuse(
        0.0, mocap_pos=np.zeros((1, 3)), mocap_vel=np.zeros((1, 3)), mocap_age_s=np.array([np.inf]),
        mocap_timeout_s=0.1, tel_pos=np.full((1, 3), np.nan), tel_vel=np.full((1, 3), np.nan),
        tel_age_s=np.array([np.inf]), tel_timeout_s=0.3, link_up=np.array([False]))
    assert never.source == ("none",) and np.isnan(never.pos_ned_m).all()


def test_telemetry_in_another_frame_never_stands_in_for_stale_mocap():
    """README CI run: a 0.16 s loop stall made mocap stale, and two sitl-mock vehicles whose
    telemetry is in their own local frames (origin at their pads, 3.75 m from the fleet frame's
    positions) were believed together at (0, 0) and maneuvered apart for real."""
    f = StateFusion(2, d_sep_m=1.0)
    mocap = np.array([[3.0, -2.25, -0.3], [-3.0, 2.25, -0.3]])
    local = np.array([[0.0, 0.0, -0.3], [-3.1, 2.2, -0.3]])   # 1: another frame; 2: agrees

    def fuse(now_s, mocap_age_s):
        return f.fuse(now_s, mocap_pos=mocap, mocap_vel=np.zeros((2, 3)),
                      mocap_age_s=np.full(2, mocap_age_s), mocap_timeout_s=0.1, tel_pos=local,
                      tel_vel=np.zeros((2, 3)), tel_age_s=np.full(2, 0.01), tel_timeout_s=0.3,
                      link_up=np.ones(2, bool))

    assert fuse(0.0, 0.01).source == ("mocap", "mocap")
    stale = fuse(0.3, 0.3)                                      # the loop stalled
    assert stale.source == ("last_known", "telemetry") and not stale.fresh[0]
    np.testing.assert_array_equal(stale.pos_ned_m[0], mocap[0])
    assert f.telemetry_agrees.tolist() == [False, True]
    local[0] = mocap[0] + [0.2, 0.0, 0.0]                       # its frame is right again
    fuse(0.4, 0.01)
    assert fuse(0.7, 0.3).source == ("telemetry", "telemetry")


def test_telemetry_positions_carry_their_error_into_the_pair_separation():
    f = StateFusion(1, d_sep_m=1.0, telemetry_error_m=0.25)
    assert _fuse(f, 0.0, 0.01, 0.05).d_sep_m[0] == pytest.approx(1.0)       # mocap: exact
    assert _fuse(f, 1.0, 0.5, 0.05).d_sep_m[0] == pytest.approx(1.5)        # own estimate
    # a pair uses the mean of its two: d_sep plus both vehicles' errors between them
    s = _fuse(f, 2.0, 5.0, 5.0)                                              # stale: growth only
    assert s.d_sep_m[0] == pytest.approx(1.0 + 2 * 0.9 * 1.0)


@pytest.mark.parametrize(("bug", "trips"), [
    (lambda v: -v, True), (lambda v: v[:, ::-1], True), (lambda v: v * 0.0, True),
    (lambda v: v + 0.05, False), (lambda v: v, False)])
def test_velocity_monitor_trips_within_a_second_on_a_frame_bug_only(bug, trips):
    mon = VelocityMonitor(1)
    rng = np.random.default_rng(3)
    raised_at = None
    for k in range(150):
        v = np.array([[0.9 * np.cos(0.02 * k), 0.2]])   # mostly north: a swap matters
        reported = bug(v) + rng.normal(0, 0.03, (1, 2))
        if mon.update(reported, v, np.array([True]), 0.02)[0]:
            raised_at = k * 0.02
    assert (raised_at is not None) == trips
    if trips:
        assert raised_at < 1.0 and mon.alarm[0]


def test_velocity_monitor_ignores_a_hovering_vehicle():
    mon = VelocityMonitor(1)
    for _ in range(100):
        mon.update(np.array([[0.1, -0.1]]), np.array([[-0.1, 0.1]]), np.array([True]), 0.02)
    assert not mon.alarm[0]


def test_mocap_tracker_converts_z_up_to_ned_and_counts_bad_datagrams():
    now = [0.0]
    tracker = MocapTracker([7, 3], MocapSettings(offset_m=(1.0, 0.0, 0.0)), lambda: now[0])
    quat = np.tile([1.0, 0, 0, 0], (2, 1))
    tracker.feed(encode_frame(1, 1_000_000, np.array([3, 99]),
                              np.array([[1.0, 2.0, 0.5], [0, 0, 0]]), quat))
    np.testing.assert_allclose(tracker.filter.pos_m[1], [2.0 + 1.0, 1.0, -0.5])   # east,north,up
    assert tracker.stats.unknown_bodies == 1 and np.isinf(tracker.age_s()[0])
    tracker.feed(b"garbage")
    tracker.feed(encode_frame(5, 1_040_000, np.array([3]), np.array([[1.0, 2.04, 0.5]]),
                              quat[:1]))
    assert tracker.stats.bad_datagrams == 1 and tracker.stats.dropped_frames == 3
    assert tracker.filter.vel_m_s[1, 0] > 0    # moving north


def test_realtime_priority_is_scoped_and_restored():
    import os

    from gcs.app import realtime

    before = os.sched_getscheduler(0)
    with realtime(0):
        assert os.sched_getscheduler(0) == before
    try:
        with realtime(5):
            inside = os.sched_getscheduler(0)
    finally:
        after = os.sched_getscheduler(0)
    assert after == before
    # root (CI, this lab machine) gets SCHED_FIFO; without the right it stays as it was
    assert inside == (os.SCHED_FIFO if os.geteuid() == 0 else before)


def _cpu_latency_target_us() -> int:
    """The kernel's current CPU latency QoS target (what reading the device returns)."""
    import os
    import struct

    from gcs.app import CPU_LATENCY_QOS

    fd = os.open(CPU_LATENCY_QOS, os.O_RDONLY)
    try:
        return int(struct.unpack("=i", os.read(fd, 4))[0])
    finally:
        os.close(fd)


def test_cpu_latency_request_holds_while_inside_and_is_dropped_after(caplog):
    import os

    from gcs.app import CPU_LATENCY_QOS, cpu_latency

    if not os.access(CPU_LATENCY_QOS, os.W_OK):   # without the right: a warning, and it flies
        with cpu_latency(0):
            pass
        assert "gcs.cpu_latency_us 0 refused" in caplog.text
        return
    before = _cpu_latency_target_us()
    with cpu_latency(None):
        assert _cpu_latency_target_us() == before
    with cpu_latency(0):
        assert _cpu_latency_target_us() == 0
    assert _cpu_latency_target_us() == before
    assert not caplog.text


@pytest.mark.parametrize(("device", "reason"), [
    ("absent/cpu_dma_latency", "No such file"),           # the open refused
    ("/dev/full", "No space left"),                        # the write refused
])
def test_a_refused_cpu_latency_request_is_one_warning_naming_the_key(tmp_path, caplog, device,
                                                                     reason):
    from gcs.app import cpu_latency

    ran = []
    with cpu_latency(5, device=tmp_path / device):
        ran.append(True)
    assert ran == [True]
    (line,) = caplog.messages
    assert line.startswith("gcs.cpu_latency_us 5 refused (") and reason in line


def test_the_start_up_heap_is_out_of_the_collectors_reach_while_the_loop_runs():
    """gc.freeze inside (a full collection then walks only what the run made), given back
    after; an object made inside stays collectable."""
    import gc
    import weakref

    from gcs.app import frozen_heap

    class Node:
        other: object = None

    start_up = [Node() for _ in range(1000)]
    assert gc.get_freeze_count() == 0
    with frozen_heap():
        assert gc.get_freeze_count() >= len(start_up)
        a, b = Node(), Node()
        a.other, b.other = b, a                             # a cycle made during the run
        gone = weakref.ref(a)
        del a, b
        gc.collect()
        assert gone() is None
    assert gc.get_freeze_count() == 0


@pytest.mark.parametrize(("line", "error"), [
    ("realtime_priority = 120", r"gcs.realtime_priority: must be 0..99, got 120"),
    ("cpu_latency_us = -1", r"gcs.cpu_latency_us: must be 0..1000000, got -1"),
    ("cpu_latency_us = 0.5", r"gcs.cpu_latency_us: must be an integer")])
def test_scheduling_keys_ranges_are_checked(tmp_path, line, error):
    path = tmp_path / "c.toml"
    path.write_text(f"[gcs]\n{line}\n[[vehicle]]\nsystem_id = 1\nendpoint = 'udpout:h:1'\n")
    with pytest.raises(ConfigError, match=error):
        load_settings(path)
    path.write_text("[gcs]\ncpu_latency_us = 0\n[[vehicle]]\nsystem_id = 1\n"
                    "endpoint = 'udpout:h:1'\n")
    assert load_settings(path).cpu_latency_us == 0


def test_timing_ring_keeps_the_last_ticks_in_order_in_memory_taken_at_start():
    """Issue 11 soak: the latency window's memory does not grow with the ticks it holds."""
    ring = TimingRing(4)
    assert len(ring) == 0 and ring.array().shape == (0, 5)
    nbytes = ring._rows.nbytes
    for k in range(6):
        ring.append((k, k + 0.5, k + 0.75, np.nan, np.nan))
    assert len(ring) == 4 and ring._rows.nbytes == nbytes
    np.testing.assert_array_equal(ring.array()[:, 0], [2, 3, 4, 5])     # oldest first
    ring.clear()
    ring.append((9.0, 9.25, 9.5, 9.0, 0.001))
    np.testing.assert_array_equal(ring.array(), [[9.0, 9.25, 9.5, 9.0, 0.001]])


def test_loop_stats_percentiles_from_the_ring():
    stats = LoopStats(timing=TimingRing(100))
    assert stats.latency_ms() == {}
    for k in range(10):
        stats.timing.append((k * 0.02, k * 0.02 + 0.001, k * 0.02 + 0.003, np.nan,
                             0.0005 if k % 2 else np.nan))
    out = stats.latency_ms()
    assert (out["jitter_p50_ms"], out["tick_p50_ms"]) == (1.0, 2.0)
    assert out["mocap_to_setpoint_p50_ms"] is None
    assert out["prepare_p50_ms"] == 0.5         # over the ticks prepared before their frame
