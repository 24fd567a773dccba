"""sitl_mock.fleet: guidance rows to dynamics commands, vectorized over vehicles."""

from __future__ import annotations

import math

import numpy as np
import pytest

from drca_common.dynamics import GRAVITY_M_S2
from sitl_mock.fleet import GUIDANCE_WIDTH, Fleet, command_from_guidance, tilt_from_accel

NAN = math.nan


def rows(*specs: dict) -> np.ndarray:
    g = np.full((len(specs), GUIDANCE_WIDTH), NAN)
    for i, spec in enumerate(specs):
        for key, sl in (("pos", slice(0, 3)), ("vel", slice(3, 6)), ("acc", slice(6, 9))):
            if key in spec:
                g[i, sl] = spec[key]
        g[i, 9] = spec.get("yaw", NAN)
        g[i, 10] = spec.get("yaw_rate", NAN)
    return g


def test_command_mixes_position_velocity_and_acceleration_per_axis():
    pos = np.array([[0.0, 0.0, -1.0], [5.0, 5.0, -2.0]])
    g = rows({"pos": [1.0, 0.0, -2.0]}, {"pos": [NAN, NAN, -2.0], "vel": [0.5, 0.2, NAN],
                                         "acc": [NAN, NAN, NAN]})
    cmd = command_from_guidance(pos, g)
    assert cmd.vel_ned_m_s[0] == pytest.approx([1.0, 0.0, -1.5])  # KP 1, 1.5
    assert cmd.vel_ned_m_s[1] == pytest.approx([0.5, 0.2, 0.0])
    assert np.isnan(cmd.acc_ned_m_s2).all()


def test_fleet_steps_vehicles_independently():
    fleet = Fleet(np.zeros((3, 3)))
    g = rows({"vel": [0, 0, -1.0]}, {}, {"vel": [0, 0, -1.0], "yaw_rate": 0.5})
    armed = np.array([True, False, True])
    for _ in range(200):
        fleet.step(g, armed, 0.01)
    z = fleet.state.pos_ned_m[:, 2]
    assert z[0] < -1.5 and z[1] == 0.0 and z[2] == pytest.approx(z[0])
    assert fleet.yaw_rad[0] == 0.0 and fleet.yaw_rad[2] > 0.5
    assert fleet.thrust_ratio[1] == 0.0 and fleet.thrust_ratio[0] == pytest.approx(1.0, abs=0.05)


def test_long_steps_are_substepped():
    a, b = Fleet(np.zeros((1, 3))), Fleet(np.zeros((1, 3)))
    g = rows({"vel": [0, 0, -1.0]})
    a.step(g, np.array([True]), 0.2)
    for _ in range(10):
        b.step(g, np.array([True]), 0.02)
    assert a.state.pos_ned_m == pytest.approx(b.state.pos_ned_m)


def test_tilt_signs():
    roll, pitch, thrust = tilt_from_accel(np.array([[1.0, 0, 0], [0, 1.0, 0]]), np.zeros(2))
    assert pitch[0] < 0 and roll[0] == pytest.approx(0.0)  # forward: nose down
    assert roll[1] > 0 and pitch[1] == pytest.approx(0.0)  # right: right wing down
    assert thrust == pytest.approx(np.hypot(1.0, GRAVITY_M_S2) / GRAVITY_M_S2)
