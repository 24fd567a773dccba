"""The fleet service's rules in virtual time: refusals of ``fly``, a lost link and the rejoin,
an operator's hold ending a run. Real ServiceLoop and FleetService on unopened VehicleLinks
(their sends go nowhere) whose telemetry the test writes; a fake clock; no sockets."""

from __future__ import annotations

import asyncio
import dataclasses

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mav

from gcs.app import START_CONFIRM_S, START_RECHECK_S, _check_starts
from gcs.core.params import DrcaParams
from gcs.io.mavlink.autopilots import PREARM
from gcs.io.mavlink.link import VehicleLink
from gcs.mission import parse_mission
from gcs.service.loop import ServiceLoop
from gcs.service.service import FleetService, Refused
from gcs.settings import MocapSettings, Settings, VehicleSettings

HOP = """\
vehicle 1, start => (0, 0);
takeoff 1, alt => 1;
goto 1, (3, 0), speed => 1;
arrive 1, timeout => 30;
land 1;
"""


class FakeClock:
    def __init__(self) -> None:
        self.t_s = 100.0

    def now_s(self) -> float:
        return self.t_s

    async def sleep_until(self, t_s: float) -> None:
        self.t_s = max(self.t_s, t_s)


def _service(pads_ned_m) -> tuple[FleetService, FakeClock]:
    clock = FakeClock()
    settings = Settings(vehicles=tuple(VehicleSettings(i + 1, f"udpout:127.0.0.1:{9000 + i}")
                                       for i in range(len(pads_ned_m))),
                        mocap=MocapSettings(source="none"))
    links = [VehicleLink(v, None, now_s=clock.now_s) for v in settings.vehicles]  # type: ignore[arg-type]
    loop = ServiceLoop(settings, DrcaParams(), links, None, clock, None)
    for link, pad in zip(links, pads_ned_m, strict=True):
        t = link.telemetry
        t.autopilot, t.pos_ned_m, t.vel_ned_m_s = mav.MAV_AUTOPILOT_PX4, np.array(pad, float), \
            np.zeros(3)
        t.landed_state = 1 if pad[2] == 0 else 2
        t.system_status = mav.MAV_STATE_STANDBY
        t.sensors_present = t.sensors_health = PREARM
    _hear(loop, clock, range(len(links)))
    loop.frame_known[:] = loop.ready[:] = True      # what connect_vehicle sets
    return FleetService(settings, loop), clock


def _hear(loop: ServiceLoop, clock: FakeClock, rows) -> None:
    for i in rows:
        t = loop.links[i].telemetry
        t.heartbeat_t_s = t.position_t_s = t.sys_status_t_s = t.landed_state_t_s = clock.t_s


def _tick(service: FleetService, clock: FakeClock, heard=None) -> None:
    clock.t_s += 0.02
    _hear(service.loop, clock, range(len(service.links)) if heard is None else heard)
    service.loop.tick(clock.t_s)


def test_fly_is_refused_for_each_reason_in_one_line_naming_the_vehicle():
    service, clock = _service([[0, 0, 0], [5, 5, -1.0]])
    _tick(service, clock)
    hop = parse_mission(HOP, "hop.mission")
    up = parse_mission("vehicle 2, start => (5, 5);\ntakeoff 2, alt => 1;\nland 2;\n",
                       "up.mission")
    alien = parse_mission("vehicle 7, start => (0, 0);\ntakeoff 7, alt => 1;\nland 7;\n",
                          "x.mission")
    params = parse_mission("param d_sep_m => 0.5;\n" + HOP, "p.mission")
    for mission, match in ((up, r"^vehicle 2: airborne, and mission up starts it on the ground"),
                           (alien, r"vehicle\(s\) \[7\] are not configured"),
                           (params, r"param lines differ")):
        with pytest.raises(Refused, match=match):
            service.check_mission(mission)
    service.loop.ready[0] = False
    with pytest.raises(Refused, match=r"^vehicle 1: not connected or not ready$"):
        service.check_mission(hop)
    service.loop.ready[0] = True
    assert service.check_mission(hop) == [0]
    service.loop.fleet.start_run("r1", hop)
    with pytest.raises(Refused, match=r"^vehicle 1: busy in run r1$"):
        service.check_mission(hop)


def test_fly_away_from_its_start_for_a_second_is_refused_and_one_stray_sample_is_not():
    service, clock = _service([[0, 0, 0], [5, 5, -1.0]])
    _tick(service, clock)
    far = parse_mission(HOP.replace("(0, 0)", "(2, 0)"), "far.mission")
    t0_s = clock.t_s
    with pytest.raises(Refused, match=r"^vehicle 1 is at \(north 0\.00, east 0\.00\) m in the "
                                      r"fleet frame, 2\.00 m from its mission start \(north "
                                      r"2\.00, east 0\.00\); fleet.start_tolerance_m is 1$"):
        asyncio.run(service.submit(far))
    assert clock.t_s - t0_s == pytest.approx(START_CONFIRM_S, abs=START_RECHECK_S)
    assert not service.loop.pending and not service.loop.fleet.runs    # nothing armed
    tel = service.links[0].telemetry
    tel.pos_ned_m = np.array([3.0, 0.0, 0.0])        # one stray sample, then back on its pad
    sleep_until = clock.sleep_until

    async def back_on_the_pad(t_s: float) -> None:
        tel.pos_ned_m = np.zeros(3)
        await sleep_until(t_s)

    clock.sleep_until = back_on_the_pad              # type: ignore[method-assign]
    hop = parse_mission(HOP, "hop.mission")
    asyncio.run(_check_starts(service.loop, hop, 1.0, [0]))


def test_a_lost_vehicle_leaves_its_run_and_rejoins_holding_when_heard_again():
    service, clock = _service([[0, 0, -1.0], [5, 5, -1.0]])
    loop = service.loop
    loop.fleet.start_run("r1", parse_mission(HOP.replace("(0, 0)", "(0, 0), alt => 1")
                                             .replace("takeoff 1, alt => 1;\n", ""),
                                             "air.mission"))
    _tick(service, clock)
    for _ in range(int(3.5 / 0.02)):                  # vehicle 1 silent for 3.5 s
        _tick(service, clock, heard=[1])
    # its run gave up on it: r1 (vehicle 1 alone) ended, not completed
    assert 1 in loop.state.lost and not loop.fleet.runs and not loop.fleet.run_of
    (summary,) = loop.finished
    assert summary["abandoned"] == {"1": "link lost"} and not summary["completed"]
    assert not loop.fleet.last.send[0]                    # and a lost vehicle gets nothing
    _tick(service, clock)                                 # heard again
    assert loop.fleet.mode[0] == "hold"
    index, action, _ = loop.commands.get_nowait()
    assert (index, action) == (0, "rejoin")
    # the rejoin (OFFBOARD only if armed and airborne; this one reports disarmed) clears it
    asyncio.run(loop.carry_out(0, "rejoin"))
    assert 1 not in loop.state.lost
    _tick(service, clock)
    assert loop.fleet.last.send[0] and loop.phase[0] == "hover"


def test_a_vehicle_rejoined_in_the_air_flies_again_and_its_disarm_then_fails_it(monkeypatch):
    """An armed, airborne vehicle that rejoins is back in OFFBOARD and flying for the daemon:
    its arming change from then on (a disarm) is its autopilot's."""
    service, clock = _service([[0, 0, -1.0]])
    loop, link = service.loop, service.links[0]
    offboard: list[int] = []

    async def set_offboard() -> None:
        offboard.append(link.sys_id)

    async def no_wait(_s: float) -> None:
        pass

    events: list[tuple[str, dict[str, object]]] = []
    loop.event_sinks.append(lambda t, kind, fields: events.append((kind, fields)))
    monkeypatch.setattr(link, "set_offboard", set_offboard)
    monkeypatch.setattr(asyncio, "sleep", no_wait)
    link.telemetry.base_mode = mav.MAV_MODE_FLAG_SAFETY_ARMED
    link.telemetry.arming_changes = 3
    _tick(service, clock)
    asyncio.run(loop.carry_out(0, "rejoin"))
    assert offboard == [1] and 1 in loop.flying
    _tick(service, clock)
    assert "unexpected_disarm" not in [k for k, _ in events]
    link.telemetry.base_mode, link.telemetry.arming_changes = 0, 4    # disarmed in the air
    _tick(service, clock)
    assert ("unexpected_disarm", {"vehicle": 1, "error": "vehicle 1: disarmed by its "
                                  "autopilot while flying the mission"}) in events
    assert 1 not in loop.flying


def test_an_operator_hold_ends_the_run_failed_and_its_vehicle_holds_where_it_is():
    service, clock = _service([[0, 0, -1.0]])
    loop = service.loop
    finished = []
    loop.run_sinks.append(lambda run_id, summary: finished.append(summary))
    loop.fleet.start_run("r1", parse_mission(HOP.replace("(0, 0)", "(0, 0), alt => 1")
                                             .replace("takeoff 1, alt => 1;\n", ""),
                                             "air.mission"))
    for _ in range(10):
        _tick(service, clock)
    assert loop.phase[0] == "goto"
    assert service.hold([]) == [1]
    assert [s["failed"] for s in finished] == ["vehicle 1: held by operator"]
    assert not finished[0]["completed"] and not loop.fleet.runs
    _tick(service, clock)
    assert loop.phase[0] == "hover"
    np.testing.assert_allclose(loop.fleet.target_ned_m[0], [0, 0, -1.0])
    with pytest.raises(Refused, match=r"^vehicles: \[4\] not configured"):
        service.land([4])
    with pytest.raises(Refused, match=r"^vehicles: estop names its vehicles"):
        service.estop([])


def test_a_vehicle_landed_on_its_own_command_is_free_again_once_disarmed_on_the_ground():
    service, clock = _service([[0, 0, 0]])
    loop = service.loop
    loop.landing.add(1)
    loop.links[0].telemetry.base_mode = mav.MAV_MODE_FLAG_SAFETY_ARMED     # still armed
    _tick(service, clock)
    assert 1 in loop.landing and loop.commands.empty()
    loop.links[0].telemetry.base_mode = 0
    _tick(service, clock)
    # free for the next run, and put back into its offboard mode (ArduPilot: not armable in
    # LAND, so its pre-arm bit would keep it "not ready")
    assert 1 not in loop.landing
    assert loop.commands.get_nowait()[:2] == (0, "offboard")
    assert service.check_mission(parse_mission(HOP, "hop.mission")) == [0]


def test_an_estopped_vehicle_gets_no_setpoints_until_it_is_down_and_disarmed():
    service, clock = _service([[0, 0, -1.0]])
    loop = service.loop
    loop.links[0].telemetry.base_mode = mav.MAV_MODE_FLAG_SAFETY_ARMED
    _tick(service, clock)
    assert service.estop([1]) == [1]
    assert loop.commands.get_nowait()[:2] == (0, "estop")
    _tick(service, clock)
    assert not loop.fleet.last.send[0]
    t = loop.links[0].telemetry
    t.base_mode, t.pos_ned_m, t.landed_state = 0, np.zeros(3), 1      # fell, disarmed
    _tick(service, clock)
    _tick(service, clock)
    assert 1 not in loop.estopped and loop.fleet.last.send[0]


def test_a_vehicle_whose_frame_is_not_known_yet_is_not_used():
    service, _ = _service([[0, 0, 0], [5, 5, 0]])
    loop = service.loop
    loop.frame_known[1] = False           # connected, its frame -> fleet frame not set yet
    snap = loop.take_snapshot()
    assert snap.fresh[0] and not snap.fresh[1]
    assert np.isnan(snap.pos_ned_m[1]).all()     # never "seen" in another vehicle's place
    loop.frame_known[1] = True
    assert loop.take_snapshot().fresh[1]


def test_a_setpoint_that_fails_the_gate_leaves_as_a_zero_velocity_hold_and_is_counted(
        monkeypatch):
    """The last gate before the radio (setpoints_sane): the vehicle whose setpoint failed it is
    sent a zero velocity, counted and reported; the others get theirs, in the same send."""
    service, clock = _service([[0, 0, -1.0], [5, 0, -1.0]])
    loop, sent, events = service.loop, [], []
    monkeypatch.setattr(loop.sender, "send", lambda rows, vel: sent.append(
        (np.array(rows), np.array(vel))) or [])
    loop.event_sinks.append(lambda t_s, kind, fields: events.append((kind, fields)))
    step = loop.fleet.step
    for sane in ([True, True], [True, False]):
        monkeypatch.setattr(loop.fleet, "step", lambda snap, sane=sane: dataclasses.replace(
            step(snap), sane=np.array(sane)))
        _tick(service, clock)
        rows, vel = sent[-1]
        assert rows.tolist() == [0, 1]
        want = loop.last_output.setpoint_vel_ned_m_s.copy()
        want[~np.array(sane)] = 0.0
        assert np.array_equal(vel, want)
    assert np.isfinite(sent[-1][1]).all() and (sent[-1][1][1] == 0).all()
    assert loop.rejected["setpoints"] == 1
    assert [f["vehicle"] for k, f in events if k == "setpoint_refused"] == [2]
