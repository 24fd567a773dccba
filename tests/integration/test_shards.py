"""Shards over real Zenoh on loopback (docs/sharding.md): the states exchange and its gate, and
two ``drca-gcs sim`` daemons, each flying its own sitl-mock network, through their border."""

from __future__ import annotations

import asyncio
import json
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import zenoh

from gcs.core.fleet_state import FleetSnapshot
from gcs.io.shard import ShardLink, encode, states_key
from gcs.settings import ShardSettings
from gcs.sim.sharded import grade_border
from tests.integration.zenoh_helpers import FLEET, endpoint, session_config

ROOT = Path(__file__).resolve().parents[2]
pytestmark = [pytest.mark.integration, pytest.mark.timeout(180)]


def _snapshot(pos_ned_m) -> FleetSnapshot:
    pos = np.asarray(pos_ned_m, float)
    n = len(pos)
    return FleetSnapshot(pos, np.zeros((n, 3)), ("mocap",) * n, np.full(n, 0.01),
                         np.ones(n, bool), np.full(n, 1.0))


def _until(predicate, timeout_s: float = 5.0) -> None:
    end = time.monotonic() + timeout_s
    while not predicate():
        assert time.monotonic() < end, "timed out"
        time.sleep(0.02)


def test_shards_exchange_states_and_refuse_a_non_peer_and_a_malformed_message():
    ep = endpoint()
    with zenoh.open(session_config("peer", listen=ep)) as s_a, \
            zenoh.open(session_config("peer", connect=ep)) as s_b, \
            zenoh.open(session_config("peer", connect=ep)) as hostile:
        a = ShardLink(ShardSettings(id="a", peers=("b",)), FLEET, s_a)
        b = ShardLink(ShardSettings(id="b"), FLEET, s_b)
        snap_a = _snapshot([[0, 0, -1], [3, 0, -1]])
        snap_b = _snapshot([[0, 6, -1]])
        two, one = np.ones(2, bool), np.ones(1, bool)
        _until(lambda: (len(a.exchange([1, 2], snap_a, two, np.zeros((2, 3)))),
                        len(b.exchange([1], snap_b, one, np.zeros((1, 3))))) == (1, 2))
        # (both publish on every try)
        np.testing.assert_allclose(b.remote.obstacles(time.time()).pos_ned_m,
                                   [[0, 0, -1], [3, 0, -1]])
        # a shard a is not locked to (x), and garbage in b's name
        good = encode(np.array([9]), np.array([[1.0, 1.0, -1.0]]), np.zeros((1, 3)),
                      np.zeros((1, 3)),
                      np.array([1.0]), np.array([time.time()]), np.ones(1, bool), time.time())
        hostile.put(states_key(FLEET, "x"), good)
        _until(lambda: a.counts["refused_not_peer"] >= 1)
        received = a.counts["received"]
        hostile.put(states_key(FLEET, "b"), b"DRSH\x02\x00\xff\xff" + bytes(8))
        _until(lambda: a.counts["received"] > received)
        obstacles = a.exchange([1, 2], snap_a, two, np.zeros((2, 3)))
        assert a.counts["refused_malformed"] == 1 and "records need" in a.last_error
        assert len(obstacles) == 1                    # b's last good sample stays; no x
        np.testing.assert_allclose(obstacles.pos_ned_m, [[0, 6, -1]])
        stats = a.stats()
        assert stats["remote_shards"] == ["b"] and stats["remote_vehicles"] == 1
        a.close()
        b.close()


async def _sim(mission: str, shard: str, tmp: Path, *zenoh_flags: str):
    log = tmp / f"{shard}.mcap"
    proc = await asyncio.create_subprocess_exec(
        sys.executable, "-m", "gcs", "sim", str(ROOT / "missions" / mission), "--json",
        "--quiet", "--log", str(log), "--fleet", FLEET, "--shard", shard, *zenoh_flags,
        stdout=asyncio.subprocess.PIPE, stderr=asyncio.subprocess.PIPE, cwd=ROOT)
    out, err = await proc.communicate()
    assert out, err.decode()[-2000:]
    return proc.returncode, json.loads(out), log.with_suffix(".truth")


@pytest.mark.alone                 # four real-time processes: not beside other tests (Makefile)
@pytest.mark.asyncio
async def test_two_sharded_daemons_keep_d_sep_across_their_border_on_truth(tmp_path):
    """Each daemon flies two sitl-mock vehicles head-on into the other's two (0.3 m lateral
    offset: blind, they would pass at 0.3 m); each knows the others only from Zenoh."""
    west_ep, east_ep = endpoint(), endpoint()
    # started at once, each connects to the other: whichever listens first is reached at once
    (rc_w, west, truth_w), (rc_e, east, truth_e) = await asyncio.gather(
        _sim("shard_west.mission", "west", tmp_path, "--zenoh-listen", west_ep,
             "--zenoh-connect", east_ep),
        _sim("shard_east.mission", "east", tmp_path, "--zenoh-listen", east_ep,
             "--zenoh-connect", west_ep))
    border = grade_border({"west": truth_w, "east": truth_e}, d_sep_m=1.0)
    keys = ("completed", "failed", "lost_vehicles", "velocity_alarms",
            "belief_agrees_with_truth", "min_separation_m", "true_min_separation_m", "overruns",
            "rejected", "shard")
    seen = json.dumps({"west": {k: west[k] for k in keys}, "east": {k: east[k] for k in keys},
                       **border})                   # a string: pytest would cut a dict short
    for summary in (west, east):       # first: did each hear the other (Zenoh connected)?
        shard = summary["shard"]
        assert shard["remote_vehicles"] == 2 and shard["rejected_samples"] == 0, shard
        assert shard["min_border_separation_m"] >= 1.0, seen
        assert shard["remote_age_p99_ms"] < 200, seen
    assert rc_w == 0 and rc_e == 0 and west["completed"] and east["completed"], seen
    assert border["true_border_pairs_below_d_sep"] == [], seen
    assert border["true_border_min_separation_m"] >= 1.0, seen
