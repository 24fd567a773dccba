"""Autopilot adapters, the fleet frame and the autopilot watch, without a network."""

from __future__ import annotations

import asyncio
import math

import numpy as np
import pymap3d
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import common as mav

from gcs.core.params import DrcaParams
from gcs.daemon import ControlLoop
from gcs.errors import CommandRejected, ConfigError
from gcs.io.geo import frame_between, to_fleet
from gcs.io.mavlink.autopilots import PX4, ArduPilot, adapter_for
from gcs.io.mavlink.link import Telemetry
from gcs.mission import parse_mission
from gcs.settings import FleetSettings, Settings, VehicleSettings, load_settings

ORIGIN = (47.397742, 8.545594, 489.4)


# ---- fleet frame --------------------------------------------------------------------------
@settings(max_examples=60, deadline=None)
@given(st.floats(-800, 800), st.floats(-800, 800), st.floats(-5, 5),
       st.floats(-60, 60), st.floats(-60, 60), st.floats(-5, 0))
def test_vehicle_frame_agrees_with_the_geodetic_chain(dn, de, dalt, n, e, d):
    """Local NED at a vehicle origin up to 1.1 km away -> fleet NED: the rigid transform equals
    pymap3d's ned2geodetic -> geodetic2ned to a centimetre horizontally."""
    v_origin = (*pymap3d.ned2geodetic(dn, de, -dalt, *ORIGIN),)
    frame = frame_between(v_origin, ORIGIN)
    pos, _ = to_fleet(frame.offset_ne_m[None], frame.rot_ne[None], np.zeros(1),
                      np.array([[n, e, d]]), np.zeros((1, 3)))
    exact = np.array(pymap3d.geodetic2ned(*pymap3d.ned2geodetic(n, e, d, *v_origin), *ORIGIN))
    assert np.allclose(pos[0, :2], exact[:2], atol=0.01)
    assert pos[0, 2] == d                                # heights stay the vehicle's own


def test_frame_of_the_fleet_origin_is_identity_and_setpoints_rotate_back():
    same = frame_between(ORIGIN, ORIGIN)
    assert np.allclose(same.offset_ne_m, 0, atol=1e-9) and np.allclose(same.rot_ne, np.eye(2))
    far = frame_between(pymap3d.ned2geodetic(0, 5000, 0, *ORIGIN), ORIGIN)
    assert np.allclose(far.rot_ne @ far.rot_ne.T, np.eye(2))
    assert 1e-5 < abs(far.rot_ne[0, 1]) < 1e-3          # tangent planes 5 km apart differ


def test_fleet_settings_are_checked(tmp_path):
    path = tmp_path / "c.toml"
    path.write_text("[fleet]\norigin = [47.4, 8.5, 489]\nstart_tolerance_m = 0.5\n"
                    "[[vehicle]]\nsystem_id = 1\nendpoint = 'udpout:h:1'\n")
    s = load_settings(path)
    assert s.fleet.origin == (47.4, 8.5, 489.0) and s.fleet.start_tolerance_m == 0.5
    assert s.ready_timeout_s == 120.0
    for bad, rule in (({"origin": (91.0, 0.0, 0.0)}, "latitude"),
                      ({"origin": (1.0, 2.0)}, r"\[lat_deg, lon_deg, alt_m\]"),
                      ({"start_tolerance_m": 0.0}, "start_tolerance_m: must be > 0")):
        with pytest.raises(ConfigError, match=rule):
            FleetSettings(**bad)


# ---- adapters against a scripted link ---------------------------------------------------
class FakeLink:
    """What an adapter uses of VehicleLink: telemetry, commands with scripted results."""

    def __init__(self, autopilot: int, results: dict[int, list[int]] | None = None,
                 heartbeat_follows: bool = True) -> None:
        self.sys_id, self.telemetry = 7, Telemetry(autopilot=autopilot)
        self.results = results or {}
        self.heartbeat_follows = heartbeat_follows
        """An accepted arming command shows in the telemetry at once (False: only when the
        test sets base_mode, as a real autopilot's next heartbeat does)."""
        self.sent: list[tuple[int, tuple[float, ...]]] = []
        self.t = 0.0

    def _now_s(self) -> float:
        return self.t

    async def command(self, command: int, *params: float, timeout_s: float = 0.5,
                      retries: int = 3) -> None:
        self.sent.append((command, params))
        self.t += timeout_s                              # each exchange takes its time
        script = self.results.get(command, [])
        result = script.pop(0) if script else mav.MAV_RESULT_ACCEPTED
        if result != mav.MAV_RESULT_ACCEPTED:
            raise CommandRejected(self.sys_id, str(command), str(result))
        if command == mav.MAV_CMD_COMPONENT_ARM_DISARM and self.heartbeat_follows:
            armed = params[0] > 0.5
            self.telemetry.base_mode = mav.MAV_MODE_FLAG_SAFETY_ARMED if armed else 0

    async def arm(self, armed: bool = True) -> None:
        await self.command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1.0 if armed else 0.0)


def test_adapter_is_chosen_by_heartbeat_autopilot():
    assert isinstance(adapter_for(mav.MAV_AUTOPILOT_ARDUPILOTMEGA), ArduPilot)
    assert isinstance(adapter_for(mav.MAV_AUTOPILOT_PX4), PX4)
    assert isinstance(adapter_for(None), PX4)


def test_ardupilot_takes_off_on_the_command_and_holds_in_brake_never_loiter():
    link = FakeLink(mav.MAV_AUTOPILOT_ARDUPILOTMEGA)
    ap = ArduPilot()
    asyncio.run(ap.takeoff(link, 1.25))
    asyncio.run(ap.set_hold(link))
    commands = [(c, p[:2]) for c, p in link.sent]
    assert commands[:2] == [(mav.MAV_CMD_DO_SET_MODE, (1, 4)),
                            (mav.MAV_CMD_COMPONENT_ARM_DISARM, (1.0,))]
    assert link.sent[2][0] == mav.MAV_CMD_NAV_TAKEOFF and link.sent[2][1][6] == 1.25
    assert commands[3] == (mav.MAV_CMD_DO_SET_MODE, (1, 17))
    assert ap.takeoff_by_command and ap.land_by_command


def test_px4_climbs_on_setpoints_and_holds_in_auto_loiter():
    link = FakeLink(mav.MAV_AUTOPILOT_PX4)
    asyncio.run(PX4().takeoff(link, 2.0))
    asyncio.run(PX4().set_hold(link))
    assert [c for c, _ in link.sent] == [mav.MAV_CMD_DO_SET_MODE,
                                         mav.MAV_CMD_COMPONENT_ARM_DISARM,
                                         mav.MAV_CMD_DO_SET_MODE]
    assert link.sent[0][1] == (1, 6, 0) and link.sent[2][1] == (1, 4, 3)
    assert PX4().in_offboard(6 << 16) and not PX4().in_offboard((4 << 16) | (3 << 24))


def test_disarm_after_landing_waits_for_on_ground_and_retries_until_accepted():
    link = FakeLink(mav.MAV_AUTOPILOT_ARDUPILOTMEGA, results={
        mav.MAV_CMD_COMPONENT_ARM_DISARM: [mav.MAV_RESULT_FAILED] * 3})
    link.telemetry.base_mode = mav.MAV_MODE_FLAG_SAFETY_ARMED
    link.telemetry.landed_state = mav.MAV_LANDED_STATE_LANDING

    async def touch_down_later() -> None:
        task = asyncio.create_task(ArduPilot().disarm_landed(link, timeout_s=5.0))
        await asyncio.sleep(0.3)
        assert link.sent == []                           # not before ON_GROUND
        link.telemetry.landed_state = mav.MAV_LANDED_STATE_ON_GROUND
        await task

    asyncio.run(touch_down_later())
    assert len(link.sent) == 4 and not link.telemetry.armed     # 3 refusals, then accepted


def test_px4_disarming_itself_counts_and_a_refusal_is_bounded():
    link = FakeLink(mav.MAV_AUTOPILOT_PX4, results={
        mav.MAV_CMD_COMPONENT_ARM_DISARM: [mav.MAV_RESULT_TEMPORARILY_REJECTED] * 100})
    link.telemetry.base_mode = mav.MAV_MODE_FLAG_SAFETY_ARMED
    link.telemetry.landed_state = mav.MAV_LANDED_STATE_ON_GROUND

    async def px4_disarms() -> None:
        task = asyncio.create_task(PX4().disarm_landed(link, timeout_s=5.0))
        await asyncio.sleep(0.7)
        link.telemetry.base_mode = 0                     # "Disarmed by landing"
        await task

    asyncio.run(px4_disarms())
    link.telemetry.base_mode = mav.MAV_MODE_FLAG_SAFETY_ARMED
    with pytest.raises(CommandRejected):
        asyncio.run(PX4().disarm_landed(link, timeout_s=0.0))


def test_disarm_returns_when_the_heartbeat_says_disarmed_so_the_next_takeoff_arms():
    """PX4 ACKs the disarm and reports it in its next heartbeat (up to 1 s later). Touch and
    go on sitl-mock failed this way: the takeoff right after the disarm saw the stale armed
    flag, skipped arming, and the heartbeat then said disarmed mid-mission."""
    link = FakeLink(mav.MAV_AUTOPILOT_PX4, heartbeat_follows=False)
    link.telemetry.base_mode = mav.MAV_MODE_FLAG_SAFETY_ARMED
    link.telemetry.landed_state = mav.MAV_LANDED_STATE_ON_GROUND

    async def land_then_take_off() -> None:
        task = asyncio.create_task(PX4().disarm_landed(link, timeout_s=5.0))
        await asyncio.sleep(0.3)
        assert not task.done() and len(link.sent) == 1   # accepted, not yet reported
        link.telemetry.base_mode = 0                     # the heartbeat
        await task
        await PX4().takeoff(link, 1.0)

    asyncio.run(land_then_take_off())
    assert [p[0] for c, p in link.sent if c == mav.MAV_CMD_COMPONENT_ARM_DISARM] == [0.0, 1.0]


def test_readiness_names_what_is_missing_and_times_out():
    link = FakeLink(mav.MAV_AUTOPILOT_ARDUPILOTMEGA)
    ap, t = ArduPilot(), link.telemetry
    assert "LOCAL_POSITION_NED" in ap.not_ready(link, True, 0.0)
    t.position_t_s = 0.0
    assert "GPS_GLOBAL_ORIGIN" in ap.not_ready(link, True, 0.0)
    t.origin_geo = ORIGIN
    assert "SYS_STATUS" in ap.not_ready(link, True, 0.0)
    t.sys_status_t_s, t.sensors_present = 0.0, mav.MAV_SYS_STATUS_PREARM_CHECK
    assert "pre-arm" in ap.not_ready(link, True, 0.0)
    t.sensors_health = mav.MAV_SYS_STATUS_PREARM_CHECK
    assert ap.not_ready(link, True, 0.0) is None
    t.system_status, t.sensors_present = mav.MAV_STATE_UNINIT, 0
    assert "STANDBY" in PX4().not_ready(link, True, 0.0)    # PX4 boots UNINIT
    lines: list[str] = []
    t.position_t_s = -math.inf

    async def wait() -> None:
        async def clock() -> None:
            while True:
                await asyncio.sleep(0.01)
                link.t += 1.0
        tick = asyncio.create_task(clock())
        try:
            await ap.wait_ready(link, need_origin=False, timeout_s=20.0, progress=lines.append)
        finally:
            tick.cancel()

    with pytest.raises(TimeoutError, match=r"vehicle 7: not ready to arm within 20 s: no local"):
        asyncio.run(wait())
    assert lines and all(line.startswith("vehicle 7: waiting to be ready") for line in lines)


# ---- the autopilot watch --------------------------------------------------------------------
class WatchedLink:
    link_timeout_s = 3.0

    def __init__(self, sys_id: int) -> None:
        self.sys_id = sys_id
        self.telemetry = Telemetry(autopilot=mav.MAV_AUTOPILOT_ARDUPILOTMEGA, heartbeat_t_s=0.0,
                                   custom_mode=ArduPilot.GUIDED,
                                   base_mode=mav.MAV_MODE_FLAG_SAFETY_ARMED)

    def heartbeat(self, base_mode: int) -> None:
        """What VehicleLink._on_heartbeat records of the armed flag."""
        tel = self.telemetry
        tel.arming_changes += bool(base_mode) != tel.armed
        tel.base_mode = base_mode

    @property
    def autopilot(self) -> ArduPilot:
        return ArduPilot()


class Clock0:
    def now_s(self) -> float:
        return 0.0


def _loop(links: list[WatchedLink]) -> tuple[ControlLoop, list[tuple[str, dict[str, object]]]]:
    text = "".join(f"vehicle {link.sys_id}, start => ({k * 5}, 0);\n"
                   for k, link in enumerate(links))
    mission = parse_mission(text + "".join(f"takeoff {link.sys_id}, alt => 1;\n"
                                           for link in links))
    settings_ = Settings(vehicles=tuple(VehicleSettings(link.sys_id, "udpout:h:1")
                                        for link in links))
    loop = ControlLoop(settings_, DrcaParams(), mission, links, None, Clock0(), None)
    events: list[tuple[str, dict[str, object]]] = []
    loop.event_sinks.append(lambda t, kind, fields: events.append((kind, fields)))
    return loop, events


def test_unexpected_mode_change_fails_that_vehicle_and_texts_are_events():
    links = [WatchedLink(1), WatchedLink(2)]
    loop, events = _loop(links)
    loop._watch_autopilots(0.0)
    loop._start_flying(0)
    loop._start_flying(1)
    links[1].telemetry.statustext = [(mav.MAV_SEVERITY_WARNING, "EKF variance")]
    links[1].telemetry.statustext_count = 1
    links[1].telemetry.custom_mode = ArduPilot.LAND              # its own failsafe landing
    loop._watch_autopilots(1.0)
    kinds = [k for k, _ in events]
    assert ("statustext", {"vehicle": 2, "severity": 4, "text": "EKF variance"}) in events
    assert "mode_changed" in kinds and "unexpected_mode" in kinds
    assert loop.state.autopilot_failures == {2} and loop.state.done.is_set()
    assert loop.state.failure == "vehicle 2: left GUIDED for LAND on its own"
    assert 1 in loop.flying and 2 not in loop.flying


def test_disarm_while_flying_is_unexpected_but_a_commanded_landing_is_not():
    links = [WatchedLink(1), WatchedLink(2)]
    loop, events = _loop(links)
    loop._watch_autopilots(0.0)
    loop._start_flying(0)                    # 2 is landing (the mission took it out)
    for link in links:
        link.heartbeat(0)
    loop._watch_autopilots(1.0)
    failures = [f for k, f in events if k == "unexpected_disarm"]
    assert [f["vehicle"] for f in failures] == [1]
    assert loop.state.autopilot_failures == {1}


def test_a_disarm_and_the_next_arming_between_two_watches_are_both_events():
    """Touch and go on a loaded machine: the disarm's heartbeat and the re-arming's can both
    arrive between two ticks, the second after the takeoff made the vehicle flying again.
    Both are events, and neither fails it (only the mission's takeoff re-arms)."""
    links = [WatchedLink(1), WatchedLink(2)]
    loop, events = _loop(links)
    loop._watch_autopilots(0.0)
    for link in links:
        link.heartbeat(0)                    # landed and disarmed
    loop._start_flying(0)                    # 1 has taken off again, 2 not yet
    for link in links:
        link.heartbeat(mav.MAV_MODE_FLAG_SAFETY_ARMED)   # the flag reads as before
    loop._watch_autopilots(1.0)
    arming = [(k, f["vehicle"]) for k, f in events if k in ("armed", "disarmed")]
    assert arming == [("disarmed", 1), ("armed", 1), ("disarmed", 2), ("armed", 2)]
    assert "unexpected_disarm" not in [k for k, _ in events]
    assert not loop.state.autopilot_failures
    loop._watch_autopilots(2.0)              # nothing new: no more events
    assert len([k for k, _ in events if k in ("armed", "disarmed")]) == 4


def test_the_landings_disarm_seen_only_after_the_next_takeoff_does_not_fail_the_vehicle():
    """Touch and go: the watch last looked while the vehicle was still armed from its landing;
    the disarm's heartbeat, and the next takeoff's accepted arming (PX4's heartbeat not yet
    armed), both came before it looked again. That disarm is the landing's; one after the new
    arming is the autopilot's and fails the vehicle."""
    links = [WatchedLink(1)]
    loop, events = _loop(links)
    heartbeat = links[0].heartbeat
    loop._watch_autopilots(0.0)                  # armed, landing: not flying
    heartbeat(0)                                 # the landing's disarm
    loop._start_flying(0)                        # the next takeoff's arming was accepted
    loop._watch_autopilots(1.0)
    heartbeat(mav.MAV_MODE_FLAG_SAFETY_ARMED)
    loop._watch_autopilots(2.0)
    assert [k for k, _ in events] == ["disarmed", "armed"]
    assert not loop.state.autopilot_failures
    heartbeat(0)                                 # disarmed while flying
    loop._watch_autopilots(3.0)
    assert [k for k, _ in events][-2:] == ["disarmed", "unexpected_disarm"]
    assert loop.state.autopilot_failures == {1}


# ---- failsafe parameters ------------------------------------------------------------------
class ParamLink(FakeLink):
    """Answers PARAM_REQUEST_READ / PARAM_SET like the autopilot's parameter store."""

    def __init__(self, autopilot: int, store: dict[str, tuple[float, int]],
                 readonly: bool = False) -> None:
        super().__init__(autopilot)
        self.store, self.readonly, self.set_calls = store, readonly, []

    def request_param(self, name: str) -> None:
        self.t += 0.5
        if name in self.store:
            self.telemetry.params[name] = self.store[name]

    def set_param(self, name: str, wire_value: float, param_type: int) -> None:
        self.set_calls.append((name, wire_value, param_type))
        if not self.readonly:
            self.store[name] = (wire_value, param_type)
        self.request_param(name)


def _px4_int(value: int) -> float:
    import struct
    return struct.unpack("<f", struct.pack("<i", value))[0]


def test_px4_rtl_on_offboard_loss_is_refused_or_set_to_hold_and_read_back():
    store = {"COM_OBL_RC_ACT": (_px4_int(0), mav.MAV_PARAM_TYPE_INT32),
             "COM_OF_LOSS_T": (1.0, mav.MAV_PARAM_TYPE_REAL32)}
    link = ParamLink(mav.MAV_AUTOPILOT_PX4, dict(store))
    problems = asyncio.run(PX4().check_failsafes(link, set_them=False))
    assert problems == ["vehicle 7: PX4 parameter COM_OBL_RC_ACT is 0, expected 4 or 5 "
                        "(offboard loss: 4 Land, 5 Hold; the default falls back to RTL "
                        "without RC)"]
    assert asyncio.run(PX4().check_failsafes(link, set_them=True)) == []
    assert link.set_calls == [("COM_OBL_RC_ACT", _px4_int(5), mav.MAV_PARAM_TYPE_INT32)]
    stuck = ParamLink(mav.MAV_AUTOPILOT_PX4, dict(store), readonly=True)
    assert "is 0, expected 4 or 5" in asyncio.run(PX4().check_failsafes(stuck, True))[0]


def test_ardupilot_gcs_failsafe_must_land_and_an_unanswered_parameter_is_named():
    link = ParamLink(mav.MAV_AUTOPILOT_ARDUPILOTMEGA,
                     {"FS_GCS_ENABLE": (1.0, mav.MAV_PARAM_TYPE_INT8)})
    problems = asyncio.run(ArduPilot().check_failsafes(link, set_them=False))
    assert problems[0].startswith("vehicle 7: ArduPilot parameter FS_GCS_ENABLE is 1, "
                                  "expected 5 or 7")
    assert "GUID_TIMEOUT is no answer" in problems[1]


def test_a_loop_stall_longer_than_the_offboard_loss_timeout_fails_the_flying_vehicle():
    links = [WatchedLink(1), WatchedLink(2)]
    loop, events = _loop(links)
    loop._start_flying(0)
    loop._watch_setpoint_gap(2.52, 2.5)              # 2.5 s < ArduPilot's GUID_TIMEOUT 3 s
    assert not loop.state.autopilot_failures
    loop._watch_setpoint_gap(6.0, 3.48)              # its own failsafe took over
    assert loop.state.autopilot_failures == {1}      # vehicle 2 is not flying: not failed
    assert loop.state.failure.startswith("vehicle 1: no setpoints for 3.48 s")
    assert [f["vehicle"] for k, f in events if k == "setpoint_gap"] == [1]


# ---- mocap forwarding ---------------------------------------------------------------------
@settings(max_examples=60, deadline=None)
@given(st.floats(-3.1, 3.1), st.floats(-1.4, 1.4), st.floats(-3.1, 3.1))
def test_forwarded_attitude_is_the_vehicles_frd_in_ned(roll, pitch, yaw):
    """A body whose FRD axes are rotated by (roll, pitch, yaw) from NED, seen by a z-up ENU
    mocap (FLU body), is forwarded as exactly those Euler angles."""
    from gcs.io.mocap_forward import euler_zyx, matrix_to_quat, ned_frd, quat_to_matrix
    from gcs.settings import ENU_TO_NED

    cr, sr, cp, sp, cy, sy = (math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch),
                              math.cos(yaw), math.sin(yaw))
    r_ned_frd = np.array([[cp * cy, sr * sp * cy - cr * sy, cr * sp * cy + sr * sy],
                          [cp * sy, sr * sp * sy + cr * cy, cr * sp * sy - sr * cy],
                          [-sp, sr * cp, cr * cp]])
    a = np.array(ENU_TO_NED)
    q = matrix_to_quat((a.T @ r_ned_frd @ np.diag([1.0, -1.0, -1.0]))[None])
    # (the sqrt-based matrix -> quaternion is good to sqrt(eps): 1e-8, plenty for attitude)
    assert np.allclose(quat_to_matrix(q)[0], a.T @ r_ned_frd @ np.diag([1.0, -1.0, -1.0]),
                       atol=1e-6)
    got = euler_zyx(ned_frd(q, a))[0]
    assert np.allclose(np.angle(np.exp(1j * (got - [roll, pitch, yaw]))), 0, atol=1e-6)


def test_mocap_forward_setting_is_checked():
    from gcs.settings import MocapSettings
    assert MocapSettings().forward == "none" and MocapSettings().forward_rate_hz == 30.0
    with pytest.raises(ConfigError, match=r"mocap\.forward: must be one of"):
        MocapSettings(forward="vicon")
    with pytest.raises(ConfigError, match="forward_rate_hz"):
        MocapSettings(forward_rate_hz=0.0)
