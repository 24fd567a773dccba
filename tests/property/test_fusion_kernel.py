"""The compiled state fusion (gcs/kernels/fusion_numba.py) is the numpy reference
(gcs.core.fleet_state.StateFusion): the same snapshot and the same state after every tick,
exactly, over sequences of ticks whose samples go stale, come back, disagree, jump, overflow and
are NaN, with the link going down and up."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from gcs.core.fleet_state import StateFusion
from gcs.core.plausibility import Plausibility
from gcs.kernels.fusion_numba import CompiledStateFusion

STATE = ("last_pos", "last_speed", "last_fresh_t", "rejected_mocap", "rejected_telemetry",
         "telemetry_ok", "telemetry_refused", "telemetry_agrees")
#: Mostly plausible values near each other, many on a 0.25 lattice (so the gates' and the
#: agreement's limits are met exactly and decided both ways), and hostile ones.
LATTICE = st.integers(-12, 12).map(lambda k: 0.25 * k)
VALUES = st.one_of(LATTICE, st.floats(-3.0, 3.0, width=64), st.sampled_from(
    [29.9, 30.1, 1000.0, 1000.5, -500.0, 5.0, 1e200, -1e200, np.inf, -np.inf, np.nan]))
AGES = st.sampled_from([0.0, 0.01, 0.05, 0.1, 0.11, 0.5, 0.6, 3.0, np.inf])


@st.composite
def ticks(draw, n: int):
    def vec() -> np.ndarray:
        return draw(arrays(float, (n, 3), elements=VALUES))
    mocap_pos = vec()
    tel_pos = mocap_pos + draw(arrays(float, (n, 3), elements=LATTICE)) if draw(
        st.booleans()) else vec()        # near the mocap position: the agreement's limit
    return {"mocap_pos": mocap_pos, "mocap_vel": vec(),
            "mocap_age_s": draw(arrays(float, n, elements=AGES)),
            "tel_pos": tel_pos, "tel_vel": vec(),
            "tel_age_s": draw(arrays(float, n, elements=AGES)),
            "link_up": draw(arrays(bool, n))}


@st.composite
def runs(draw):
    n = draw(st.integers(1, 6))
    dt_s = st.sampled_from([0.0, 0.02, 0.1, 0.25, 0.5, 1.0, 7.0])
    steps = draw(st.lists(st.tuples(dt_s, ticks(n)), min_size=1, max_size=8))
    return n, steps


@settings(max_examples=400, deadline=None)
@given(runs(), st.sampled_from([0.0, 0.25]), st.sampled_from([2.0, 0.5]),
       st.sampled_from([Plausibility(), Plausibility(horizontal_m=4.0, up_min_m=-1.0,
                                                     up_max_m=2.5, max_speed_m_s=2.0,
                                                     jump_slack_m=0.0)]))
def test_compiled_fusion_is_the_reference(run, telemetry_error_m, cap_m, gate):
    n, steps = run
    kw = {"uncertainty_cap_m": cap_m, "plausibility": gate,
          "telemetry_error_m": telemetry_error_m}
    ref, out = StateFusion(n, 1.0, **kw), CompiledStateFusion(n, 1.0, **kw)
    now_s = 0.0
    for dt_s, tick in steps:
        now_s += dt_s
        args = {"mocap_timeout_s": 0.1, "tel_timeout_s": 0.5, **tick}
        a = ref.fuse(now_s, **{k: v.copy() for k, v in args.items()
                                if isinstance(v, np.ndarray)},
                     mocap_timeout_s=0.1, tel_timeout_s=0.5)
        b = out.fuse(now_s, **{k: v for k, v in args.items() if isinstance(v, np.ndarray)},
                     mocap_timeout_s=0.1, tel_timeout_s=0.5)
        for name in ("pos_ned_m", "vel_ned_m_s", "age_s", "fresh", "d_sep_m"):
            np.testing.assert_array_equal(getattr(b, name), getattr(a, name), err_msg=name)
        assert b.source == a.source
        for name in STATE:
            np.testing.assert_array_equal(getattr(out, name), getattr(ref, name),
                                          err_msg=name)


def test_a_fleet_that_comes_and_goes_is_fused_alike():
    """A plain run of 40 vehicles over 200 ticks: mocap drops out for some, telemetry lags
    for others, one vehicle is never seen; every tick agrees."""
    rng = np.random.default_rng(7)
    n = 40
    ref, out = StateFusion(n, 1.0, telemetry_error_m=0.1), CompiledStateFusion(
        n, 1.0, telemetry_error_m=0.1)
    pos = rng.uniform(-5, 5, (n, 3))
    for k in range(200):
        vel = rng.normal(0, 0.5, (n, 3))
        pos = pos + 0.02 * vel
        m_age = np.where(rng.random(n) < 0.2, 1.0, 0.01)
        t_age = np.where(rng.random(n) < 0.3, 2.0, 0.05)
        m_age[0] = t_age[0] = np.inf
        args = {"mocap_pos": pos.copy(), "mocap_vel": vel.copy(), "mocap_age_s": m_age,
                "tel_pos": pos + rng.normal(0, 0.05, (n, 3)), "tel_vel": vel,
                "tel_age_s": t_age, "link_up": rng.random(n) < 0.9,
                "mocap_timeout_s": 0.1, "tel_timeout_s": 0.5}
        a, b = ref.fuse(0.02 * k, **args), out.fuse(0.02 * k, **args)
        np.testing.assert_array_equal(b.pos_ned_m, a.pos_ned_m)
        np.testing.assert_array_equal(b.d_sep_m, a.d_sep_m)
        np.testing.assert_array_equal(b.age_s, a.age_s)
        assert b.source == a.source
    assert "none" in a.source and "last_known" in a.source and "telemetry" in a.source


def _both(n: int, **kw):
    return StateFusion(n, 1.0, **kw), CompiledStateFusion(n, 1.0, **kw)


def _fuse_both(fusions, now_s: float, mocap_pos, tel_pos, *, mocap_vel=None, tel_age_s=0.0):
    z = np.zeros((1, 3))
    args = {"mocap_pos": np.array([mocap_pos], float),
            "mocap_vel": z if mocap_vel is None else np.array([mocap_vel], float),
            "mocap_age_s": np.zeros(1), "mocap_timeout_s": 0.1,
            "tel_pos": np.array([tel_pos], float), "tel_vel": z,
            "tel_age_s": np.full(1, tel_age_s), "tel_timeout_s": 0.5,
            "link_up": np.ones(1, bool)}
    return [f.fuse(now_s, **args) for f in fusions]


@pytest.mark.parametrize(("offset_m", "agrees"), [(0.75, True), (0.7500001, False)])
def test_the_agreement_limit_is_inclusive_in_both(offset_m, agrees):
    """Telemetry exactly TELEMETRY_AGREE_M + telemetry_error_m (0.5 + 0.25) from mocap agrees."""
    fusions = _both(1, telemetry_error_m=0.25)
    _fuse_both(fusions, 0.0, (0.0, 0.0, -1.0), (offset_m, 0.0, -1.0))
    assert [bool(f.telemetry_agrees[0]) for f in fusions] == [agrees, agrees]


@pytest.mark.parametrize(("jump_m", "ok"), [(1.0, True), (1.0000001, False)])
def test_the_jump_limit_is_inclusive_in_both(jump_m, ok):
    """max_speed 2 m/s over 0.5 s with no slack allows exactly 1 m."""
    fusions = _both(1, plausibility=Plausibility(max_speed_m_s=2.0, jump_slack_m=0.0))
    _fuse_both(fusions, 0.0, (0.0, 0.0, -1.0), (0.0, 0.0, -1.0))
    snaps = _fuse_both(fusions, 0.5, (jump_m, 0.0, -1.0), (jump_m, 0.0, -1.0))
    assert [s.source[0] == "mocap" for s in snaps] == [ok, ok]


@pytest.mark.parametrize(("speed_m_s", "ok"), [(2.0, True), (2.0000001, False)])
def test_the_speed_limit_is_inclusive_in_both(speed_m_s, ok):
    fusions = _both(1, plausibility=Plausibility(max_speed_m_s=2.0))
    snaps = _fuse_both(fusions, 0.0, (0.0, 0.0, -1.0), (9.0, 9.0, -1.0),
                       mocap_vel=(0.0, speed_m_s, 0.0))
    assert [s.source[0] == "mocap" for s in snaps] == [ok, ok]
