"""Acceptance of ``drca-gcs serve`` (issue 11): one service process on sitl-mock over loopback,
missions and commands from other processes (the ``drca-gcs`` clients), judged on the truth log.

One networked run: vehicle 3 is taken off by a one-vehicle mission and left hovering at (0, 0);
its link is cut for 5 s and restored (it rejoins holding); then mission A (vehicle 1) and
mission B (vehicle 2) are submitted one after the other and both fly through where vehicle 3
hovers; then mission C takes vehicle 1 up again and ``hold`` stops it, and ``land`` brings
vehicles 1 and 3 down. No pair is ever below d_sep in the truth.
"""

from __future__ import annotations

import asyncio
import json
import sys
import time

import numpy as np
import pytest
import zenoh

from drca_common.truth_log import read_truth
from gcs.core.params import DrcaParams
from gcs.io.ports import free_tcp_port, free_udp_port
from gcs.service.app import run_service
from gcs.settings import FleetSettings, MocapSettings, Settings, VehicleSettings, ZenohSettings
from gcs.sim.networked import sitl_mock
from gcs.sim.truth import grade_truth
from tests.integration.udp_proxy import UdpProxy
from tests.integration.zenoh_helpers import session_config

pytestmark = [pytest.mark.integration, pytest.mark.asyncio, pytest.mark.timeout(240)]

#: hold / land must take effect this soon after the service receives them [s] (issue 11).
EFFECT_WITHIN_S = 0.5

WORLD = """\
vehicle 1, start => (-5, 0);
vehicle 2, start => (0, 5);
vehicle 3, start => (-3, -3);
takeoff 1, alt => 1;
"""
HOVER3 = """\
vehicle 3, start => (-3, -3);
takeoff 3, alt => 1;
goto 3, (0, 0), speed => 1;
arrive 3, timeout => 20;
"""
MISSION_A = """\
vehicle 1, start => (-5, 0);
takeoff 1, alt => 1;
goto 1, (4, 0), speed => 1;
arrive 1, timeout => 30;
land 1;
"""
MISSION_B = """\
vehicle 2, start => (0, 5);
takeoff 2, alt => 1;
goto 2, (0, -4), speed => 1;
arrive 2, timeout => 30;
land 2;
"""
MISSION_C = """\
vehicle 1, start => ({n:.2f}, {e:.2f});
takeoff 1, alt => 1;
goto 1, (9, {e:.2f}), speed => 1;
arrive 1, timeout => 30;
land 1;
"""


async def _client(endpoint: str, *args: str, timeout_s: float = 90.0
                  ) -> tuple[int, dict, str]:
    proc = await asyncio.create_subprocess_exec(
        sys.executable, "-m", "gcs", *args, "--zenoh-connect", endpoint, "--fleet", "test",
        stdout=asyncio.subprocess.PIPE, stderr=asyncio.subprocess.PIPE)
    try:
        out, err = await asyncio.wait_for(proc.communicate(), timeout_s)
    finally:
        if proc.returncode is None:
            proc.kill()
            await proc.wait()
    lines = out.decode().strip().splitlines()
    return proc.returncode or 0, json.loads(lines[-1]) if lines else {}, err.decode()


def _raw_get(endpoint: str, command: str, payload: bytes) -> dict:
    """A query with any payload, from a plain Zenoh session (not through the CLI)."""
    with zenoh.open(session_config("peer", connect=endpoint)) as session:
        time.sleep(0.5)                              # let the peers meet
        for reply in session.get(f"drca/test/cmd/{command}", payload=payload, timeout=5.0):
            if reply.ok is not None:
                return json.loads(reply.ok.payload.to_bytes())
    raise AssertionError(f"no reply to cmd/{command}")


class Sampler:
    """Every 10 ms: (wall time, fused positions, each vehicle's own reported velocity)."""

    def __init__(self, service) -> None:
        self.service, self.rows = service, []

    async def run(self) -> None:
        while True:
            snap = self.service.loop.snapshot
            if snap is not None:
                vel = np.array([link.telemetry.vel_ned_m_s for link in self.service.links])
                self.rows.append((time.time(), snap.pos_ned_m.copy(), vel))
            await asyncio.sleep(0.01)

    def at(self, t0: float):
        return next(r for r in self.rows if r[0] >= t0)

    def first_after(self, t0: float, row: int, condition) -> float:
        for t, pos, vel in self.rows:
            if t >= t0 and condition(pos[row], vel[row]):
                return t - t0
        return float("inf")


async def _until(predicate, timeout_s: float, what: str) -> None:
    async with asyncio.timeout(timeout_s):
        while not predicate():
            await asyncio.sleep(0.05)
    assert predicate(), what


async def test_serve_flies_missions_one_after_another_around_a_hoverer_and_obeys(tmp_path):
    for name, text in (("world", WORLD), ("hover3", HOVER3), ("a", MISSION_A),
                       ("b", MISSION_B)):
        (tmp_path / f"{name}.mission").write_text(text)
    truth_path, mocap_port = tmp_path / "run.truth", free_udp_port()
    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    events: list[tuple[float, str, dict]] = []
    got: dict = {}
    async with sitl_mock(tmp_path / "world.mission", mocap_port,
                         ["--ideal", "--truth-log", str(truth_path)]) as ports:
        proxies = {s: await UdpProxy(p).__aenter__() for s, p in ports.items()}
        settings = Settings(
            vehicles=tuple(VehicleSettings(s, f"udpout:127.0.0.1:{proxies[s].port}")
                           for s in sorted(ports)),
            mocap=MocapSettings(listen=f"127.0.0.1:{mocap_port}"), log_dir=tmp_path,
            fleet=FleetSettings(),
            zenoh=ZenohSettings(fleet="test", listen=(endpoint,), multicast_scouting=False))
        stop = asyncio.Event()

        def on_service(service, commands) -> None:
            got["service"] = service
            service.loop.event_sinks.append(lambda t, kind, f: events.append((t, kind, f)))

        serve = asyncio.create_task(run_service(settings, log_path=tmp_path / "serve.mcap",
                                                stop=stop, on_service=on_service))
        sampler_task = None
        try:
            await _until(lambda: "service" in got, 20, "service up")
            service = got["service"]
            sampler = Sampler(service)
            sampler_task = asyncio.create_task(sampler.run())
            await _until(lambda: service.loop.ready.all(), 20, "every vehicle connected")
            # hostile requests are refused in one line and the service flies on
            for payload, match in ((b"\xff", "not UTF-8 JSON"), (b'{"vehicles": [0]}',
                                   "each must be an integer 1..255, got 0")):
                reply = await asyncio.to_thread(_raw_get, endpoint, "hold", payload)
                assert reply["ok"] is False and match in reply["error"], reply
            rc, refused, _ = await _client(endpoint, "hold", "9")
            assert rc == 2 and "[9] not configured" in refused["error"], refused
            rc, summary, err = await _client(endpoint, "fly", str(tmp_path / "hover3.mission"))
            assert rc == 0, (summary, err)

            # vehicle 3's link cut for 5 s while it hovers: it rejoins holding
            proxies[3].cut()
            await asyncio.sleep(5.0)
            proxies[3].forwarding = True
            await _until(lambda: any(k == "rejoined" and f["vehicle"] == 3
                                     for _, k, f in events), 10, "vehicle 3 rejoined")
            await _until(lambda: service.links[2].in_offboard(), 5, "vehicle 3 in OFFBOARD")
            assert service.loop.fleet.mode[2] == "hold"
            rejoined_at = service.loop.snapshot.pos_ned_m[2].copy()
            rejoined_t = time.time()

            # two missions one after the other, both through where vehicle 3 holds
            for name in ("a", "b"):
                rc, summary, err = await _client(endpoint, "fly", str(tmp_path / f"{name}.mission"))
                assert rc == 0, (name, summary, err)
                assert summary["completed"] and summary["collisions"] == 0, summary
            # vehicle 3 was avoiding (DRCA moved it off its hold point), and holds it again
            moved_m = max(np.linalg.norm(pos[2, :2] - rejoined_at[:2])
                          for t, pos, _ in sampler.rows if t > rejoined_t)
            assert moved_m > 0.1, moved_m
            await _until(lambda: np.linalg.norm(service.loop.snapshot.pos_ned_m[2] - rejoined_at)
                         < 0.3, 15, "vehicle 3 back at its hold point")
            assert [k for _, k, _ in events].count("run_started") == 3

            # mission C starts vehicle 1 where mission A left it; a busy vehicle is refused:
            n, e = service.loop.snapshot.pos_ned_m[0, :2]
            (tmp_path / "c.mission").write_text(MISSION_C.format(n=n, e=e))
            # a busy vehicle is refused: vehicle 1 is in mission C while C is submitted again
            fly_c = asyncio.create_task(_client(endpoint, "fly", str(tmp_path / "c.mission")))
            await _until(lambda: 1 in service.loop.fleet.run_of, 20, "mission C started")
            rc, refused, _ = await _client(endpoint, "fly", str(tmp_path / "c.mission"))
            assert rc == 2 and refused["code"] == "refused" and "busy" in refused["error"]
            await _until(lambda: service.loop.phase[0] == "goto"
                         and np.linalg.norm(service.loop.snapshot.vel_ned_m_s[0, :2]) > 0.8,
                         20, "vehicle 1 on its way")
            rc, held, _ = await _client(endpoint, "hold", "1")
            assert rc == 0 and held["vehicles"] == [1], held
            rc, summary_c, _ = await fly_c
            assert rc == 1 and "held by operator" in summary_c["failed"], summary_c
            rc, landed, _ = await _client(endpoint, "land", "1", "3")
            assert rc == 0 and landed["vehicles"] == [1, 3], landed
            await _until(lambda: service.loop.on_ground[[0, 2]].all()
                         and not any(link.telemetry.armed for link in service.links),
                         20, "vehicles 1 and 3 landed and disarmed")
            # measured once the effects are past (the clients return on the reply)
            # effect = the vehicle's own reported velocity answers: hold, its speed along the
            # way it flew drops 10 % (braking begun; the velocity path brakes at most u_max dt
            # below the measured speed per tick, ~2 m/s^2: halved is also reported); land, it
            # descends at 0.1 m/s
            going = sampler.at(held["received_unix_s"])[2][0, :2]
            hold_s, halved_s = (sampler.first_after(
                held["received_unix_s"], 0, lambda p, v, f=f: v[:2] @ going < f * (going @ going))
                for f in (0.9, 0.5))
            land_s = [sampler.first_after(landed["received_unix_s"], row,
                                          lambda p, v: v[2] > 0.1) for row in (0, 2)]
            rc, status, _ = await _client(endpoint, "status")
            assert rc == 0 and status["service"]["runs"] == {}
            assert [r["completed"] for r in status["service"]["finished"]] == [
                True, True, True, False]
        finally:
            stop.set()
            closing = await asyncio.wait_for(serve, 60)
            if sampler_task is not None:
                sampler_task.cancel()
            for proxy in proxies.values():
                await proxy.__aexit__()
    print(f"hold took effect {hold_s:.3f} s (speed halved {halved_s:.3f} s), land "
          f"{land_s[0]:.3f} / {land_s[1]:.3f} s after receipt; vehicle 3 rejoined at "
          f"{np.round(rejoined_at, 2)}, moved {moved_m:.2f} m off its hold point to avoid")
    assert hold_s <= EFFECT_WITHIN_S and max(land_s) <= EFFECT_WITHIN_S, (hold_s, land_s)
    truth = read_truth(truth_path.read_bytes())
    params = DrcaParams()
    graded = grade_truth(truth, [1, 2, 3], params.d_sep_m, params.gamma_m)
    print(f"true minimum separation {graded['true_min_separation_m']:.3f} m; service "
          f"{closing['metrics']['min_separation_m']:.3f} m")
    assert graded["true_collisions"] == 0, graded
    assert graded["true_min_separation_m"] >= params.d_sep_m, graded
