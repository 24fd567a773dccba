"""Flight log round trip, Foxglove channels, and reading a log cut short (the writer was killed)."""

from __future__ import annotations

import contextlib
import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader

from gcs.errors import LogFormatError
from gcs.log.background import BackgroundFlightLog
from gcs.log.flightlog import TICK_FIELDS, FlightLogWriter, read_log

ROOT = Path(__file__).resolve().parents[2]

N = 3
START_NS = 1_700_000_000_123_456_789


def _record(k: int) -> dict:
    rec = {name: np.full((N, *shape), float(k)) for name, shape in TICK_FIELDS.items()}
    rec["setpoint_acc_ned_m_s2"] = np.full((N, 3), np.nan)
    rec["in_bound"] = np.array([True, False, k % 2 == 0])
    rec["conflict"] = np.array([False, k >= 10, False])
    rec["present"] = np.ones(N, bool)
    rec["mode"] = ["free", "maintain", "maneuver"]
    rec["phase"] = ["goto"] * N
    return rec


def _write(path, ticks: int, close: bool = True) -> FlightLogWriter:
    writer = FlightLogWriter(path, flush_every_s=0.5, start_unix_ns=START_NS)
    writer.meta({"vehicles": {"sys_id": [4, 2, 7]}, "params": {"d_sep_m": 1.0, "gamma_m": 6.0},
                 "kind": "test"})
    for k in range(ticks):
        writer.tick(k * 0.02, _record(k))
        if k == 10:
            writer.event(k * 0.02, "conflict_entered", vehicle=2)
            writer.statustext(k * 0.02, 7, 4, "Preflight Fail: baro")
    if close:
        writer.close()
    return writer


def test_round_trip(tmp_path):
    path = tmp_path / "a.mcap"
    _write(path, 100)
    log = read_log(path)
    assert not log.truncated
    assert log.vehicle_ids == [4, 2, 7]
    np.testing.assert_allclose(log.t_s, np.arange(100) * 0.02)
    assert log.fields["pos_ned_m"].shape == (100, N, 3)
    assert log.fields["pos_ned_m"][42, 1, 2] == 42.0
    assert np.isnan(log.fields["setpoint_acc_ned_m_s2"]).all()       # NaN survives as null
    assert list(log.fields["in_bound"][3]) == [1.0, 0.0, 0.0]
    assert list(log.labels["mode"][5]) == ["free", "maintain", "maneuver"]
    assert list(log.labels["source"][5]) == ["", "", ""]             # lockstep: no source
    assert log.events == [
        {"t_s": 0.2, "kind": "conflict_entered", "vehicle": 2},
        {"t_s": 0.2, "kind": "statustext", "vehicle": 7, "severity": 4,
         "text": "Preflight Fail: baro"}]


def test_foxglove_channels_schemas_and_unix_ns_times(tmp_path):
    path = tmp_path / "f.mcap"
    _write(path, 60)
    with open(path, "rb") as fh:
        reader = make_reader(fh)
        summary = reader.get_summary()
        assert summary is not None and summary.chunk_indexes      # chunked, with an index
        topics = {c.topic: summary.schemas[c.schema_id] for c in summary.channels.values()}
        msgs = list(reader.iter_messages())
    assert {t: s.name for t, s in topics.items()} == {
        "/drca/meta": "drca.Meta", "/drca/events": "foxglove.Log", "/drca/fleet": "drca.Fleet",
        "/tf": "foxglove.FrameTransform",
        **{f"/drca/vehicle/{i}": "drca.VehicleState" for i in (4, 2, 7)},
        **{f"/drca/vehicle/{i}/scene": "foxglove.SceneUpdate" for i in (4, 2, 7)}}
    for schema in topics.values():
        assert schema.encoding == "jsonschema"
        body = json.loads(schema.data)
        assert body["title"] == schema.name and body["properties"]   # a real schema
    by_topic: dict[str, list] = {}
    for _, channel, message in msgs:
        by_topic.setdefault(channel.topic, []).append(message)
        assert channel.message_encoding == "json"
    state = [json.loads(m.data) for m in by_topic["/drca/vehicle/2"]]
    assert [s["sys_id"] for s in state] == [2] * 60                  # rows by vehicle id
    times = [m.log_time for m in by_topic["/drca/vehicle/2"]]
    assert times[0] == START_NS and times[-1] == START_NS + round(59 * 0.02 * 1e9)
    assert state[-1]["t_s"] == pytest.approx(59 * 0.02)              # loop time stays a field
    scenes = [json.loads(m.data) for m in by_topic["/drca/vehicle/7/scene"]]
    assert len(scenes) == 12                 # 10 Hz over 1.2 s (vehicle index 2: ticks 2, 7, ...)
    ent = scenes[-1]["entities"][0]
    assert ent["frame_id"] == "ned" and ent["spheres"][0]["pose"]["position"]["x"] == 57.0
    assert sorted(c["size"]["x"] for c in ent["cylinders"]) == [2.0, 12.0]   # d_sep, gamma
    assert ent["arrows"][0]["shaft_length"] == pytest.approx(np.hypot(57.0, 57.0))
    logs = [json.loads(m.data) for m in by_topic["/drca/events"]]
    assert [(x["level"], x["name"]) for x in logs] == [(2, "drca-gcs"), (3, "vehicle 7")]
    assert logs[0]["timestamp"] == {"sec": (START_NS + 200_000_000) // 10**9,
                                    "nsec": (START_NS + 200_000_000) % 10**9}
    fleet = json.loads(by_topic["/drca/fleet"][-1].data)
    assert fleet["min_separation_m"] == 0.0 and fleet["in_conflict"] == 1


def test_log_cut_anywhere_reads_back_every_complete_chunk(tmp_path):
    path = tmp_path / "b.mcap"
    _write(path, 200)
    data = path.read_bytes()
    with open(path, "rb") as fh:
        chunks = make_reader(fh).get_summary().chunk_indexes
    for cut_fraction in (0.3, 0.77, 0.999):
        cut_at = int(len(data) * cut_fraction)
        cut = tmp_path / "cut.mcap"
        cut.write_bytes(data[:cut_at])
        log = read_log(cut)
        assert log.truncated
        complete = [c for c in chunks if c.chunk_start_offset + c.chunk_length <= cut_at]
        last_ns = max(c.message_end_time for c in complete)
        assert len(log.t_s) > 0
        np.testing.assert_allclose(log.t_s, np.arange(len(log.t_s)) * 0.02)   # a clean prefix
        assert log.t_s[-1] >= round((last_ns - START_NS) / 1e9, 6) - 0.02 - 1e-9


def test_unclosed_writer_loses_at_most_the_flush_interval(tmp_path):
    path = tmp_path / "c.mcap"
    writer = _write(path, 200, close=False)   # like a kill -9: no footer, no final flush
    log = read_log(path)
    assert log.truncated
    assert log.t_s[-1] >= 199 * 0.02 - 0.5 - 1e-9
    writer.close()


def test_daemon_rate_cost_per_tick(tmp_path):
    """100 vehicles at 50 Hz: writing a tick must stay well inside the 20 ms period (CPU time,
    the fastest of 50: robust to a busy machine; about 4 ms here, 0.3 ms for 4 vehicles)."""
    writer = FlightLogWriter(tmp_path / "big.mcap")
    ids = list(range(1, 101))
    writer.meta({"vehicles": {"sys_id": ids}, "params": {"d_sep_m": 1.0, "gamma_m": 6.0}})
    rec = {name: np.random.default_rng(0).normal(size=(100, *shape))
           for name, shape in TICK_FIELDS.items()}
    rec.update(present=np.ones(100, bool), mode=["free"] * 100, phase=["goto"] * 100)
    per_tick_ms = []
    for k in range(50):
        t0 = time.process_time()
        writer.tick(k * 0.02, rec)
        per_tick_ms.append((time.process_time() - t0) * 1e3)
    writer.close()
    assert min(per_tick_ms) < 8.0, per_tick_ms


def test_not_a_log(tmp_path):
    path = tmp_path / "d.mcap"
    path.write_bytes(b"\x89MCAP0\r\n")
    with pytest.raises(LogFormatError, match="not a drca-gcs flight log"):
        read_log(path)


def test_background_log_rotates_into_files_that_each_read_on_their_own(tmp_path):
    """serve's log: a new file every rotate_every_s of loop time, meta first in each, the
    loop-time anchor kept, nothing lost or doubled at a boundary."""
    path = tmp_path / "serve.mcap"
    with BackgroundFlightLog(path, rotate_every_s=10.0, start_unix_ns=START_NS) as writer:
        writer.meta({"vehicles": {"sys_id": [4, 2, 7]}, "params": {"d_sep_m": 1.0},
                     "kind": "serve"})
        for k in range(1500):                           # 30 s of 50 Hz ticks from t = 3 s
            while writer._queue.qsize() > 100:         # a loop's pace: the writer keeps up
                time.sleep(0.001)
            writer.tick(3.0 + k * 0.02, _record(k))
            if k % 500 == 250:
                writer.event(3.0 + k * 0.02, "run_started", run=k)
        assert writer.path == tmp_path / "serve.2.mcap" and writer.files == 3
    logs = [read_log(tmp_path / name) for name in ("serve.mcap", "serve.1.mcap", "serve.2.mcap")]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["serve.1.mcap", "serve.2.mcap",
                                                          "serve.mcap"]
    for log in logs:
        assert not log.truncated and log.vehicle_ids == [4, 2, 7] and log.meta["kind"] == "serve"
    t_s = np.concatenate([log.t_s for log in logs])
    np.testing.assert_allclose(t_s, 3.0 + np.arange(1500) * 0.02)      # in order, none twice
    assert [log.t_s[0] for log in logs[1:]] == pytest.approx([13.0, 23.0])
    assert [[e["run"] for e in log.events] for log in logs] == [[250], [750], [1250]]
    with open(tmp_path / "serve.1.mcap", "rb") as f:
        stats = make_reader(f).get_summary().statistics
    assert stats.message_start_time == START_NS + 13_000_000_000       # the same anchor


_SCRIPT = """
import os, signal, sys
from gcs.log.background import BackgroundFlightLog
log = BackgroundFlightLog(sys.argv[1])
log.meta({"vehicles": {"sys_id": [1]}, "params": {"d_sep_m": 1.0}, "kind": "run"})
for k in range(100):
    log.tick(k * 0.02, {"pos_ned_m": [[0.0, 0.0, -1.0]]})
if sys.argv[2] == "kill":
    log._queue.put(None)
    log._feeder.join()                        # all of it is in the pipe, then the daemon dies
    os.kill(os.getpid(), signal.SIGKILL)
log.close()
"""


@pytest.mark.parametrize("end", ["close", "kill"])
def test_the_writer_process_serves_a_script_on_stdin_and_outlives_a_killed_daemon(tmp_path,
                                                                                   end):
    """The writer is its own interpreter (not multiprocessing's spawn, which needs the parent's
    main module to be a file); a daemon killed with -9 leaves the log of what it had handed
    over, complete."""
    path = tmp_path / "d.mcap"
    proc = subprocess.run([sys.executable, "-", str(path), end], input=_SCRIPT.encode(),
                          cwd=ROOT, capture_output=True, timeout=60)
    assert proc.returncode == (0 if end == "close" else -9), proc.stderr.decode()
    deadline = time.monotonic() + 20
    while end == "kill" and time.monotonic() < deadline:       # the orphaned writer finishes
        with contextlib.suppress(Exception):
            if not read_log(path).truncated:
                break
        time.sleep(0.1)
    log = read_log(path)
    assert not log.truncated and len(log.t_s) == 100
