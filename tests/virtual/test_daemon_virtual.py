"""The daemon's logic in virtual time: sitl_mock's vehicles on in-memory wires, a virtual clock.

Every test here runs ``run_daemon`` whole (start-up, arming, the 50 Hz loop, commands, shutdown,
summary) against sitl_mock's realistic PX4 in the same event loop, on one virtual clock
(tests/virtual/virtual_loop.py, ``@virtual_time``): tens of
seconds of flight in about a second, and timing asserted exactly (no overrun is possible, so none
is allowed). What needs real sockets or processes stays in tests/integration/test_daemon.py.
"""

from __future__ import annotations

import asyncio
import time
from collections.abc import Awaitable, Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from pymavlink import mavutil
from pymavlink.dialects.v20 import common as mav

from gcs import app
from gcs.app import MissionStartError, run_daemon
from gcs.clock import LoopClock
from gcs.daemon import ControlLoop
from gcs.io.ports import free_udp_port
from gcs.log.flightlog import read_log
from gcs.mission import load_mission
from tests.virtual.memory_sitl import MemorySitl, daemon_settings, endpoint_of, memory_fleet
from tests.virtual.virtual_loop import VirtualTimeLoop, virtual_time

pytestmark = [pytest.mark.timeout(60)]

TICK_S = 0.02
#: PX4's start-up is realistic in the first test; the others shorten it to ready-to-arm in 1 s.
FAST_START = ("--ekf-warmup-s", "1", "--tick-hz", "50")

SHORT = """\
vehicle 1, start => (0, 0);
vehicle 2, start => (6, 0);
takeoff 1, alt => 1.0;
takeoff 2, alt => 1.0;
barrier;
goto 1, (0, 2), speed => 1.0;
arrive 1, timeout => 20;
barrier;
land 1;
land 2;
"""

#: Vehicle 2 crosses the line vehicles 1 and 3 then fly along (tests/integration's TWO_PASS).
TWO_PASS = """\
vehicle 1, start => (-6, 0);
vehicle 2, start => (0, -6);
vehicle 3, start => (6, 0.5);
for my $v (1..3) { takeoff $v, alt => 1.0; }
barrier;
goto 2, (0, 0), speed => 1.0;
arrive 2, timeout => 30;
goto 1, (6, 0), speed => 1.0;
goto 3, (-6, 0.5), speed => 1.0;
arrive 1, timeout => 40;
arrive 3, timeout => 40;
barrier;
for my $v (1..3) { land $v; }
"""


def _mission(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "m.mission"
    path.write_text(text)
    return path


class Flight:
    """One run_daemon against a memory fleet, with the control loop and timings kept."""

    def __init__(self) -> None:
        self.control: ControlLoop | None = None
        self.summary: dict[str, Any] = {}
        self.virtual_s = self.wall_s = self.cpu_s = 0.0

    def on_loop(self, control: ControlLoop) -> None:
        self.control = control


async def _fly(tmp_path: Path, text: str, *, flags: tuple[str, ...] = FAST_START,
               during: Callable[[MemorySitl, Flight], Awaitable[None]] | None = None,
               mocap: bool = False, settings: dict[str, Any] | None = None,
               **kwargs: Any) -> tuple[Flight, MemorySitl]:
    """Fly ``text`` in virtual time; ``during`` runs beside the daemon (faults); with
    ``mocap``, sitl_mock's mocap emulator feeds the daemon; ``settings``: Settings fields."""
    flight, loop = Flight(), asyncio.get_running_loop()
    assert isinstance(loop, VirtualTimeLoop), type(loop)
    t0, wall0, cpu0 = loop.time(), time.perf_counter(), time.process_time()
    mocap_port = free_udp_port() if mocap else None
    async with memory_fleet(_mission(tmp_path, text), flags, mocap_port) as (sitl, network,
                                                                            mission):
        run = run_daemon(daemon_settings(mission, tmp_path, mocap_port, **(settings or {})),
                         mission,
                         log_path=tmp_path / "r.mcap", make_transport=network,
                         on_loop=flight.on_loop, **kwargs)
        side = None if during is None else asyncio.create_task(during(sitl, flight))
        try:
            flight.summary = await run
        finally:
            if side is not None:
                if side.done():
                    side.result()                   # an assertion inside ``during`` fails here
                side.cancel()
            flight.virtual_s = loop.time() - t0
            flight.wall_s, flight.cpu_s = time.perf_counter() - wall0, time.process_time() - cpu0
    print(f"virtual {flight.virtual_s:.2f} s, wall {flight.wall_s:.2f} s, "
          f"cpu {flight.cpu_s:.2f} s")
    return flight, sitl


async def _until(predicate: Callable[[], bool], step_s: float = TICK_S) -> None:
    while not predicate():
        await asyncio.sleep(step_s)


def _events(log: Any, kind: str) -> list[dict[str, Any]]:
    return [e for e in log.events if e["kind"] == kind]


@virtual_time
async def test_mission_flies_in_virtual_time_with_every_tick_on_its_deadline(tmp_path):
    flight, sitl = await _fly(tmp_path, SHORT, flags=())       # PX4's measured start-up
    s = flight.summary
    assert s["completed"] and s["failed"] is None, s
    assert s["collisions"] == 0 and s["lost_vehicles"] == []
    # no allowance: in virtual time a tick takes no time, so no deadline can be missed
    assert s["overruns"] == 0 and s["jitter_p99_ms"] == 0.0, s
    assert sitl.overruns == 0
    log = read_log(tmp_path / "r.mcap")
    np.testing.assert_allclose(np.diff(log.t_s), TICK_S, atol=1e-9)   # not one tick skipped
    assert s["ticks"] == len(log.t_s) == round(log.t_s[-1] / TICK_S) + 1
    # the realistic PX4 is ready to arm 5.4-7.5 s after boot: a start-up of seconds, virtually
    started = _events(log, "mission_started")[0]["t_s"]
    assert flight.virtual_s - s["duration_s"] > 5.0
    assert 10.0 < s["duration_s"] - started < 30.0, s["duration_s"]
    # every vehicle flew up, vehicle 1 went where it was sent, and both landed and disarmed
    pos = log.fields["pos_ned_m"]
    assert np.all(-pos[:, :, 2].min(axis=0) > 0.8)
    np.testing.assert_allclose(pos[-1, 0, :2], [0.0, 2.0], atol=0.3)
    assert np.all(-pos[-1, :, 2] < 0.1)
    assert [e["vehicle"] for e in _events(log, "disarmed_after_landing")] in ([1, 2], [2, 1])
    assert not any(v.flight.armed for v in sitl.vehicles)


@virtual_time
async def test_lost_link_is_detected_on_time_regained_and_avoided(tmp_path):
    """Vehicle 2 stops answering on its way in (the wire is cut both ways) for 5 s."""
    cut: dict[str, float] = {}

    async def cut_vehicle_2(sitl: MemorySitl, flight: Flight) -> None:
        await _until(lambda: flight.control is not None and flight.control.state.started)
        control = flight.control
        assert control is not None
        await _until(lambda: control.phase[1] != "ground" and control.state.t_s > 6.0)
        wire = sitl.wire(2)
        cut["t_s"], cut["hb_t_s"] = control.state.t_s, control.links[1].telemetry.heartbeat_t_s
        cut["clock_s"] = asyncio.get_running_loop().time()
        wire.cut = True
        await asyncio.sleep(5.0)
        wire.cut = False
        cut["restored_t_s"] = control.state.t_s

    flight, _ = await _fly(tmp_path, TWO_PASS, during=cut_vehicle_2)
    s = flight.summary
    log = read_log(tmp_path / "r.mcap")
    lost, regained = _events(log, "link_lost"), _events(log, "link_regained")
    assert [e["vehicle"] for e in lost] == [2] and [e["vehicle"] for e in regained] == [2]
    # lost at the first tick more than link_timeout_s (3 s) after its last heartbeat
    hb_age_at_cut_s = cut["clock_s"] - cut["hb_t_s"]
    assert 0.0 <= hb_age_at_cut_s <= 1.0 + TICK_S          # PX4 heartbeats at 1 Hz
    expected_t_s = cut["t_s"] - hb_age_at_cut_s + 3.0    # within a tick: t_s is the last tick's
    assert expected_t_s < lost[0]["t_s"] <= expected_t_s + 2 * TICK_S + 1e-9, (lost, cut)
    # regained within a heartbeat period of the wire coming back
    assert cut["restored_t_s"] < regained[0]["t_s"] <= cut["restored_t_s"] + 1.0 + TICK_S
    # the mission abandoned it (it does not rejoin), the others flew on past it, clear of it
    assert s["lost_vehicles"] == [2] and not s["completed"] and s["collisions"] == 0, s
    pos = log.fields["pos_ned_m"][..., :2]
    after = log.t_s > lost[0]["t_s"]
    for i in (0, 2):   # vehicles 1 and 3 finished their goto past vehicle 2's position
        assert np.linalg.norm(pos[-1, i] - pos[0, i]) > 5.0
        assert np.linalg.norm(pos[after, i] - pos[after, 1], axis=1).min() > 1.0
    assert s["overruns"] == 0


@virtual_time
async def test_vehicle_absent_at_start_is_one_line_and_nothing_flies(tmp_path):
    """Vehicle 3 is configured and in the mission but nothing answers on its endpoint."""
    text = ("vehicle 1, start => (0, 0);\nvehicle 3, start => (6, 0);\n"
            "takeoff 1, alt => 1;\ntakeoff 3, alt => 1;\nbarrier;\nland 1;\nland 3;\n")
    path = _mission(tmp_path, text)
    path.with_name("sitl.mission").write_text("vehicle 1, start => (0, 0);\n")

    loop = asyncio.get_running_loop()
    async with memory_fleet(path.with_name("sitl.mission"), FAST_START) as (sitl, network, _):
        from gcs.mission import load_mission
        mission = load_mission(path)
        settings = daemon_settings(mission, tmp_path, connect_timeout_s=1.5)
        t0 = loop.time()
        with pytest.raises(MissionStartError) as info:
            await run_daemon(settings, mission, log_path=tmp_path / "r.mcap",
                             make_transport=network)
        waited_s = loop.time() - t0
        assert not sitl.vehicle(1).flight.armed
    message = str(info.value)
    assert "\n" not in message
    assert message == (f"mission cannot start: vehicle 3: no heartbeat on {endpoint_of(3)} "
                       f"within 1.5 s"), message
    assert 1.5 <= waited_s < 1.5 + 0.5 + 1e-6          # the deadline, not a second more
    wire = network.wire(endpoint_of(3))                 # heartbeats sent, nobody to hear them
    assert wire.stats.to_vehicle == 0 and wire.stats.dropped >= 3


@virtual_time
async def test_arming_refused_fails_the_start_and_disarms_the_others(tmp_path):
    """sitl_mock's vehicle 2 has a failed gyro: PX4 refuses to arm it; vehicle 1 armed and
    must be disarmed on its pad."""
    text = ("vehicle 1, start => (0, 0);\nvehicle 2, start => (8, 0);\n"
            "takeoff 1, alt => 1;\ntakeoff 2, alt => 1;\nbarrier;\nland 1;\nland 2;\n")
    with pytest.raises(MissionStartError,
                       match=r"^mission cannot start: vehicle 2: MAV_CMD_COMPONENT_ARM_DISARM "
                             r"rejected with MAV_RESULT_\w+( \(autopilot: \"[^\"]+\"\))?$"):
        await _fly(tmp_path, text, flags=(*FAST_START, "--sensor-fault", "2:gyro"))
    log = read_log(tmp_path / "r.mcap")
    assert [e["kind"] for e in log.events].count("start_failed") == 1
    assert log.fields["pos_ned_m"].size == 0 or np.all(log.fields["pos_ned_m"][..., 2] > -0.05)
    armed = [e["vehicle"] for e in _events(log, "armed")]
    disarmed = [e["vehicle"] for e in _events(log, "disarmed")]
    assert 2 not in armed and armed == disarmed          # whoever armed was disarmed again


class FreezingClock(LoopClock):
    """The loop's clock, whose one sleep after ``at_s`` lasts ``gap_s`` longer: the daemon's
    loop stalls (a frozen process) while the vehicles fly on."""

    def __init__(self, gap_s: float) -> None:
        super().__init__()
        self.gap_s, self.at_s = gap_s, float("inf")
        self.frozen_at_s: float | None = None

    async def sleep_until(self, t_s: float) -> None:
        if self.frozen_at_s is None and t_s >= self.at_s:
            self.frozen_at_s = self.now_s()
            t_s += self.gap_s
        await super().sleep_until(t_s)


@virtual_time
async def test_frozen_daemon_is_reported_as_a_setpoint_gap(tmp_path):
    clock = FreezingClock(gap_s=1.51)           # PX4's offboard-loss timeout is 1.0 s

    async def freeze_when_flying(sitl: MemorySitl, flight: Flight) -> None:
        await _until(lambda: flight.control is not None and flight.control.state.started)
        control = flight.control
        assert control is not None
        await _until(lambda: bool(control.flying) and control.state.t_s > 5.0)
        clock.at_s = clock.now_s()

    flight, _ = await _fly(tmp_path, SHORT, clock=clock, during=freeze_when_flying)
    s = flight.summary
    log = read_log(tmp_path / "r.mcap")
    gaps = _events(log, "setpoint_gap")
    assert sorted(e["vehicle"] for e in gaps) == [1, 2], gaps
    assert not _events(log, "failsafe")          # the cause is named, not its consequence
    assert "no setpoints for 1.5" in gaps[0]["error"] and "PX4" in gaps[0]["error"]
    assert not s["completed"] and "no setpoints for 1.5" in str(s["failed"]), s["failed"]
    # the stall is the only time the loop fell behind: exactly the ticks it missed
    assert s["overruns"] == int(1.51 / TICK_S) == 75, s
    steps = np.diff(log.t_s)
    assert int(np.sum(steps > 1.5 * TICK_S)) == 1
    np.testing.assert_allclose(steps.max(), 76 * TICK_S)        # the tick after it is on time


class StoppedClock(FreezingClock):
    """A process stopped (SIGSTOP) for ``gap_s``: the clock jumps and the tick after it runs at
    once, before anything the vehicles sent meanwhile has been read."""

    async def sleep_until(self, t_s: float) -> None:
        if self.frozen_at_s is None and t_s >= self.at_s:
            self.frozen_at_s = self.now_s()
            loop = asyncio.get_running_loop()
            assert isinstance(loop, VirtualTimeLoop)
            loop.virtual_now_s = t_s + self.gap_s
            return
        await super().sleep_until(t_s)


@virtual_time
async def test_stopped_daemon_longer_than_the_link_timeout_is_a_gap_not_a_lost_link(tmp_path):
    clock = StoppedClock(gap_s=3.2)             # gcs.link_timeout_s 3 s, heartbeats at 1 Hz

    async def stop_when_flying(sitl: MemorySitl, flight: Flight) -> None:
        await _until(lambda: flight.control is not None and flight.control.state.started)
        control = flight.control
        assert control is not None
        await _until(lambda: control.flying == {1, 2} and control.state.t_s > 5.0)
        clock.at_s = clock.now_s()

    flight, _ = await _fly(tmp_path, SHORT, clock=clock, during=stop_when_flying)
    log = read_log(tmp_path / "r.mcap")
    assert sorted(e["vehicle"] for e in _events(log, "setpoint_gap")) == [1, 2]
    assert not _events(log, "link_lost"), _events(log, "link_lost")
    assert "no setpoints for 3.2" in str(flight.summary["failed"]), flight.summary


@virtual_time
async def test_stale_mocap_falls_back_to_telemetry_without_a_gap(tmp_path):
    cut: dict[str, float] = {}

    async def cut_mocap(sitl: MemorySitl, flight: Flight) -> None:
        await _until(lambda: flight.control is not None and flight.control.state.t_s > 4.0)
        assert sitl.mocap is not None and flight.control is not None
        sitl.mocap._send = lambda data: None             # the mocap feed goes silent
        cut["t_s"] = flight.control.state.t_s            # the last tick before it

    flight, _ = await _fly(tmp_path, SHORT, mocap=True, during=cut_mocap)
    s = flight.summary
    assert s["completed"] and s["collisions"] == 0 and s["overruns"] == 0, s
    log = read_log(tmp_path / "r.mcap")
    sources = log.labels["source"]
    assert set(sources[10]) == {"mocap"} and set(sources[-1]) == {"telemetry"}
    first_tel = int(np.argmax((sources == "telemetry").all(axis=1)))
    # mocap.timeout_s (0.1 s) after the last frame, and no tick without a source in between
    # (ticks start on mocap frames; with none coming, half a period after their slot time,
    # which is what t_s is: the slot 0.1 s after the cut already sees the mocap stale)
    assert cut["t_s"] + 0.1 - 1e-9 <= log.t_s[first_tel] <= cut["t_s"] + 0.1 + 2 * TICK_S + 1e-9, \
        (log.t_s[first_tel], cut)
    assert not (sources[first_tel - 1] == "last_known").any()
    # ticks on frames were prepared when their window opened; those on the clock (no frame
    # came) take the telemetry as it is when they run, so nothing of theirs is 20 ms old
    assert flight.control is not None
    prepared = np.isfinite(flight.control.stats.timing.array()[:, 4])
    assert prepared[1:150].all() and not prepared[-50:].any(), np.flatnonzero(prepared)


@virtual_time
async def test_a_failure_before_the_frame_is_reported_and_the_tick_runs_it_again(tmp_path):
    """ControlLoop.prepare raising at a window's opening (a bug it did not foresee) costs no
    tick: the event says so, the frame's tick prepares again, the mission flies on."""
    failed: list[float] = []

    async def fail_once(sitl: MemorySitl, flight: Flight) -> None:
        await _until(lambda: flight.control is not None and flight.control.state.t_s > 3.0)
        control = flight.control
        assert control is not None
        watch = control._watch_autopilots

        def broken(t_s: float) -> None:
            if not failed:
                failed.append(t_s)
                raise RuntimeError("injected")
            watch(t_s)
        control._watch_autopilots = broken          # type: ignore[method-assign]

    flight, _ = await _fly(tmp_path, SHORT, mocap=True, during=fail_once)
    s = flight.summary
    assert s["completed"] and s["overruns"] == 0 and s["rejected"]["tick_errors"] == 0, s
    errors = [e["error"] for e in _events(read_log(tmp_path / "r.mcap"), "tick_failed")]
    assert errors == ["before the frame: RuntimeError: injected"], errors


@virtual_time
async def test_mocap_ticks_send_setpoints_within_the_tick_of_the_frame(tmp_path):
    """tick_source "mocap" (the default with a mocap source): a tick starts on the frame, so
    mocap -> setpoint is the tick's own compute (none, in virtual time); on the clock a frame
    waits for the next deadline (sitl_mock's mocap is 100 Hz, unaligned with the 50 Hz slots)."""
    by_source = {}
    for source in ("mocap", "clock"):
        (tmp_path / source).mkdir()
        flight, _ = await _fly(tmp_path / source, SHORT, mocap=True,
                               settings={"tick_source": source})
        s = by_source[source] = flight.summary
        assert s["completed"] and s["collisions"] == 0 and s["overruns"] == 0, s
    assert by_source["mocap"]["mocap_to_setpoint_p99_ms"] == 0.0, by_source["mocap"]
    assert by_source["mocap"]["prepare_p50_ms"] == 0.0, by_source["mocap"]   # before the frame
    assert by_source["clock"]["prepare_p50_ms"] is None, by_source["clock"]  # in the tick
    assert by_source["clock"]["mocap_to_setpoint_p50_ms"] > 1.0, by_source["clock"]
    assert by_source["mocap"]["ticks"] == pytest.approx(by_source["clock"]["ticks"], abs=2)


@virtual_time
async def test_self_velocity_bug_is_caught_by_the_monitor_within_a_second(tmp_path):
    flight, _ = await _fly(tmp_path, SHORT, mocap=True,
                           flags=(*FAST_START, "--velocity-bug", "1:negate"))
    s = flight.summary
    log = read_log(tmp_path / "r.mcap")
    alarms = _events(log, "velocity_monitor_alarm")
    assert [e["vehicle"] for e in alarms] == [1]
    assert s["velocity_alarms"] == [1] and not s["completed"] and s["collisions"] == 0, s
    speed = np.linalg.norm(log.fields["vel_ned_m_s"][:, 0, :2], axis=1)
    moving_t = log.t_s[np.argmax(speed > 0.3)]
    assert 0.0 < alarms[0]["t_s"] - moving_t < 1.0


@virtual_time
async def test_stop_holds_one_second_then_lands_everyone(tmp_path):
    """What SIGINT/SIGTERM do (the signal itself: tests/integration): hold 1 s, land, summary."""
    stop, at = asyncio.Event(), {}

    async def stop_while_moving(sitl: MemorySitl, flight: Flight) -> None:
        await _until(lambda: flight.control is not None and flight.control.snapshot is not None
                     and float(np.abs(flight.control.snapshot.vel_ned_m_s[0, :2]).max()) > 0.5)
        assert flight.control is not None
        at["t_s"] = flight.control.state.t_s
        stop.set()

    flight, _ = await _fly(tmp_path, SHORT, stop=stop, during=stop_while_moving)
    s = flight.summary
    assert s["failed"] == "stopped by signal" and not s["completed"], s
    assert s["overruns"] == 0 and s["collisions"] == 0
    log = read_log(tmp_path / "r.mcap")
    stop_t = _events(log, "stopped_by_signal")[0]["t_s"]
    assert at["t_s"] <= stop_t <= at["t_s"] + TICK_S + 1e-9
    lands = [e for e in _events(log, "mode_changed") if e["mode"] == "AUTO.LAND"]
    assert sorted(e["vehicle"] for e in lands) == [1, 2]
    # hold first: AUTO.LAND only after HOLD_BEFORE_LAND_S (1 s), and moving less by then
    assert all(stop_t + 1.0 <= e["t_s"] < stop_t + 3.0 for e in lands), (stop_t, lands)
    speed = np.linalg.norm(log.fields["vel_ned_m_s"][:, 0, :2], axis=1)
    at_stop = speed[log.t_s <= stop_t][-1]
    assert speed[np.searchsorted(log.t_s, stop_t + 1.0)] < 0.5 * at_stop
    pos = log.fields["pos_ned_m"]
    assert np.all(-pos[-1, :, 2] < 0.1)                 # both down when the daemon returned


@virtual_time
async def test_arducopter_takes_off_and_lands_on_its_own_commands(tmp_path):
    """ArduCopter's path (docs/autopilots.md): GUIDED, MAV_CMD_NAV_TAKEOFF with no setpoints
    until IN_AIR, MAV_CMD_NAV_LAND, disarm after touchdown."""
    flight, sitl = await _fly(tmp_path, SHORT,
                              flags=("--autopilot", "ardupilot", "--ekf-warmup-s", "1",
                                     "--tick-hz", "50"))
    s = flight.summary
    assert s["completed"] and s["overruns"] == 0 and s["collisions"] == 0, s
    log = read_log(tmp_path / "r.mcap")
    assert sorted(e["vehicle"] for e in _events(log, "airborne")) == [1, 2]
    modes = {e["mode"] for e in _events(log, "mode_changed")}
    assert {"GUIDED", "LAND"} <= modes, modes
    # measured: LAND is commanded on 'arrive' 0.28 m short of the goal at 1.04 m/s, and
    # ArduCopter brakes from there in LAND: it touches down 0.82 m past the goal
    np.testing.assert_allclose(log.fields["pos_ned_m"][-1, 0, :2], [0.0, 2.0], atol=1.0)
    assert not any(v.flight.armed for v in sitl.vehicles)


@virtual_time
async def test_unanswered_command_fails_the_start_after_its_retries_and_disarms_the_others(
        tmp_path):
    """Vehicle 2 goes silent as the daemon starts its setpoint stream: its OFFBOARD switch is
    never acknowledged (0.5 s x 4 tries); vehicle 1, armed meanwhile, is disarmed again."""
    text = ("vehicle 1, start => (0, 0);\nvehicle 2, start => (8, 0);\n"
            "takeoff 1, alt => 1;\ntakeoff 2, alt => 1;\nbarrier;\nland 1;\nland 2;\n")
    cut: dict[str, float] = {}
    sitls: list[MemorySitl] = []

    async def silence_vehicle_2(sitl: MemorySitl, flight: Flight) -> None:
        await _until(lambda: flight.control is not None and flight.control.stats.ticks > 0,
                     step_s=0.001)
        sitl.wire(2).cut = True
        cut["t_s"] = asyncio.get_running_loop().time()
        sitls.append(sitl)

    loop = asyncio.get_running_loop()
    with pytest.raises(MissionStartError,
                       match=r"^mission cannot start: vehicle 2: MAV_CMD_\w+ not acknowledged "
                             r"after 4 tries$"):
        await _fly(tmp_path, text, during=silence_vehicle_2)
    failed_after_s = loop.time() - cut["t_s"]
    # cut within 1 ms of the first tick; 0.5 s of setpoint stream, then 4 tries 0.5 s apart
    assert 0.5 + 2.0 - 0.002 <= failed_after_s <= 0.5 + 2.0 + TICK_S, failed_after_s
    # the .tlog: vehicle 1 was armed (accepted), then disarmed (accepted); it is disarmed now
    tlog = mavutil.mavlink_connection(str(tmp_path / "r.tlog"))
    arming: list[tuple[str, float]] = []
    try:
        while (m := tlog.recv_match(type=["COMMAND_LONG", "COMMAND_ACK"])) is not None:
            if m.command != mav.MAV_CMD_COMPONENT_ARM_DISARM:
                continue
            if m.get_type() == "COMMAND_LONG" and m.target_system == 1 and m.confirmation == 0:
                arming.append(("arm" if m.param1 == 1.0 else "disarm", -1))
            elif m.get_type() == "COMMAND_ACK" and m.get_srcSystem() == 1:
                arming.append(("ack", m.result))
    finally:
        tlog.close()
    accepted = mav.MAV_RESULT_ACCEPTED
    assert arming == [("arm", -1), ("ack", accepted), ("disarm", -1), ("ack", accepted)], arming
    assert not sitls[0].vehicle(1).flight.armed
    log = read_log(tmp_path / "r.mcap")
    assert np.all(log.fields["pos_ned_m"][..., 2] > -0.05)          # nothing left the ground


@virtual_time
async def test_a_vehicle_off_its_start_pad_is_refused_after_the_confirmation_time(tmp_path):
    """sitl_mock boots vehicle 1 at (0, 0); the mission says (3, 0): refused, in one line, once
    a second of fresh snapshots has kept it away (a single bad sample would not)."""
    flown = tmp_path / "flown.mission"
    flown.write_text(SHORT.replace("vehicle 1, start => (0, 0);", "vehicle 1, start => (3, 0);"))
    loop = asyncio.get_running_loop()
    async with memory_fleet(_mission(tmp_path, SHORT), FAST_START) as (sitl, network, _):
        mission = load_mission(flown)
        settings = daemon_settings(mission, tmp_path)
        checked: list[float] = []
        real_check = app._start_problem

        def counting(snap, m, tol, rows=None):
            checked.append(loop.time())
            return real_check(snap, m, tol, rows)

        app._start_problem = counting
        try:
            with pytest.raises(MissionStartError, match=r"^mission cannot start: vehicle 1 is at "
                               r"\(north -?0\.\d\d, east -?0\.\d\d\) m in the fleet frame, "
                               r"3\.\d\d m from its mission start \(north 3\.00, east 0\.00\); "
                               r"fleet.start_tolerance_m is 1$"):
                await run_daemon(settings, mission, log_path=tmp_path / "r.mcap",
                                 make_transport=network)
        finally:
            app._start_problem = real_check
        assert not sitl.vehicle(1).flight.armed
    assert len(checked) >= 10 and checked[-1] - checked[0] >= app.START_CONFIRM_S, checked
