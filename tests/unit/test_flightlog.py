"""Flight log round trip, and reading a log cut short (the writer was killed)."""

from __future__ import annotations

import numpy as np
import pytest

from gcs.errors import LogFormatError
from gcs.log.flightlog import TICK_FIELDS, FlightLogWriter, read_log

N = 3


def _record(k: int) -> dict:
    rec = {name: np.full((N, *shape), float(k)) for name, shape in TICK_FIELDS.items()}
    rec["setpoint_acc_ned_m_s2"] = np.full((N, 3), np.nan)
    rec["in_bound"] = np.array([True, False, k % 2 == 0])
    rec["mode"] = ["free", "maintain", "maneuver"]
    rec["phase"] = ["goto"] * N
    return rec


def _write(path, ticks: int, close: bool = True) -> FlightLogWriter:
    writer = FlightLogWriter(path, flush_every_s=0.5)
    writer.meta({"vehicles": {"sys_id": [1, 2, 3]}, "params": {"d_sep_m": 1.0}})
    for k in range(ticks):
        writer.tick(k * 0.02, _record(k))
        if k == 10:
            writer.event(k * 0.02, "conflict_entered", vehicle=2)
    if close:
        writer.close()
    return writer


def test_round_trip(tmp_path):
    path = tmp_path / "a.mcap"
    _write(path, 100)
    log = read_log(path)
    assert not log.truncated
    assert log.vehicle_ids == [1, 2, 3]
    np.testing.assert_allclose(log.t_s, np.arange(100) * 0.02)
    assert log.fields["pos_ned_m"].shape == (100, N, 3)
    assert log.fields["pos_ned_m"][42, 1, 2] == 42.0
    assert np.isnan(log.fields["setpoint_acc_ned_m_s2"]).all()       # NaN survives as null
    assert list(log.fields["in_bound"][3]) == [1.0, 0.0, 0.0]
    assert list(log.labels["mode"][5]) == ["free", "maintain", "maneuver"]
    assert log.events == [{"t_s": 0.2, "kind": "conflict_entered", "vehicle": 2}]


@pytest.mark.parametrize("cut_fraction", [0.3, 0.77, 0.999])
def test_log_cut_anywhere_reads_back_up_to_the_cut(tmp_path, cut_fraction):
    path = tmp_path / "b.mcap"
    _write(path, 200)
    data = path.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: int(len(data) * cut_fraction)])
    log = read_log(cut)
    assert log.truncated
    assert 0 < len(log.t_s) <= 200
    # every tick before the cut is there: the record sizes are equal, so about the fraction
    assert len(log.t_s) >= int(200 * cut_fraction) - 2


def test_unclosed_writer_loses_at_most_the_flush_interval(tmp_path):
    path = tmp_path / "c.mcap"
    writer = _write(path, 200, close=False)   # like a kill -9: no footer, no final flush
    log = read_log(path)
    assert log.truncated
    assert log.t_s[-1] >= 199 * 0.02 - 0.5 - 1e-9
    writer.close()


def test_not_a_log(tmp_path):
    path = tmp_path / "d.mcap"
    path.write_bytes(b"\x89MCAP0\r\n")
    with pytest.raises(LogFormatError, match="not a drca-gcs flight log"):
        read_log(path)
