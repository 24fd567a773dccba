"""DrcaParams defaults (thesis Table 6.1) and validation messages naming the parameter."""

from __future__ import annotations

import pytest

from gcs.core.params import (
    BANK_30_ACCEL_M_S2,
    DrcaParams,
    Geofence,
    ParamError,
    params_from_mapping,
)


def test_defaults_are_the_thesis_table_6_1():
    p = DrcaParams()
    assert (p.d_sep_m, p.s_max_m_s, p.eps_m_s, p.gamma_m, p.rate_hz) == (1.0, 1.25, 1.0, 6.0, 50.0)
    assert p.u_max_m_s2 == pytest.approx(5.6638, abs=1e-4) == BANK_30_ACCEL_M_S2
    assert p.dt_gain_s == pytest.approx(0.4 * 1.25 / 5.6638, rel=1e-4)


@pytest.mark.parametrize(("kwargs", "pattern"), [
    ({"eps_m_s": 1.5}, r"eps_m_s: eps 1.5 m/s must not exceed s_max 1.25"),
    ({"gamma_m": 1.5}, r"gamma_m: gamma 1.5 m must exceed the Theorem 1 loiter spacing"),
    ({"d_sep_m": -1.0}, r"d_sep_m: must be a finite number > 0, got -1.0"),
    ({"dt_s": 0.0}, r"dt_s: must be a finite number > 0"),
    ({"u_max_m_s2": float("nan")}, r"u_max_m_s2: must be a finite number > 0"),
    ({"turn": "up"}, r"turn: must be one of"),
    ({"decomposition": "polar"}, r"decomposition: must be one of"),
])
def test_bad_values_name_parameter_and_rule(kwargs, pattern):
    with pytest.raises(ParamError, match=pattern):
        DrcaParams(**kwargs)


def test_flight_speed_check():
    DrcaParams().check_flight_speed(1.0)
    with pytest.raises(ParamError, match=r"above the mission's fastest commanded speed 0\.5"):
        DrcaParams().check_flight_speed(0.5)


def test_mapping_rejects_unknown_names_and_rederives_dt():
    with pytest.raises(ParamError, match="epsilon: unknown parameter"):
        params_from_mapping({"epsilon": 1.0})
    p = params_from_mapping({"s_max_m_s": 2.0})
    assert p.dt_gain_s == pytest.approx(0.4 * 2.0 / p.u_max_m_s2)
    assert params_from_mapping({"dt_s": 0.1}).dt_gain_s == 0.1


def test_geofence_validation():
    with pytest.raises(ParamError, match="north_min_m must be < north_max_m"):
        Geofence(1.0, 0.0, -1.0, 1.0)
