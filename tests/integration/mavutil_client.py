"""Blocking pymavlink mavutil helpers for the integration tests (run them in a thread)."""

from __future__ import annotations

import math
import time

from pymavlink import mavutil

NAN = math.nan
VEL_MASK = 0x0DC7  # ArduCopter's velocity mask: use vx, vy, vz only


def connect(url: str, **kw) -> mavutil.mavfile:
    """A mavutil connection that has seen the vehicle's heartbeat."""
    m = mavutil.mavlink_connection(url, source_system=255, source_component=190, **kw)
    if m.wait_heartbeat(timeout=5) is None:
        m.close()
        raise AssertionError(f"no heartbeat on {url}")
    return m


def setpoint(m: mavutil.mavfile, vn: float, ve: float = 0.0, vd: float = 0.0) -> None:
    m.mav.set_position_target_local_ned_send(0, m.target_system, m.target_component, 1,
                                             VEL_MASK, 0, 0, 0, vn, ve, vd, 0, 0, 0, 0, 0)


def pump(m: mavutil.mavfile, seconds: float, vel: tuple[float, float, float] | None = None,
         until=None, rate_hz: float = 10.0):
    """Read messages for `seconds` (streaming a velocity setpoint at rate_hz if given).
    Returns the first message satisfying `until`, or None."""
    end = time.monotonic() + seconds
    next_sp = time.monotonic()
    while time.monotonic() < end:
        if vel is not None and time.monotonic() >= next_sp:
            setpoint(m, *vel)
            next_sp += 1.0 / rate_hz
        msg = m.recv_match(blocking=True, timeout=0.02)
        if msg is not None and until is not None and until(msg):
            return msg
    return None


def command(m: mavutil.mavfile, cmd: int, *params: float, timeout_s: float = 2.0) -> int | None:
    """COMMAND_LONG; the MAV_RESULT of its ack, or None without ack."""
    p = [*params] + [0.0] * (7 - len(params))
    m.mav.command_long_send(m.target_system, m.target_component, cmd, 0, *p)
    ack = pump(m, timeout_s, until=lambda x: x.get_type() == "COMMAND_ACK" and x.command == cmd)
    return None if ack is None else int(ack.result)


def wait_mode(m: mavutil.mavfile, name: str, timeout_s: float = 3.0,
              vel: tuple[float, float, float] | None = None) -> float:
    """Seconds until a heartbeat reports flight mode `name`."""
    t0 = time.monotonic()
    got = pump(m, timeout_s, vel, until=lambda x: x.get_type() == "HEARTBEAT"
               and mavutil.mode_string_v10(x) == name)
    assert got is not None, f"mode {name} not reached, still {m.flightmode}"
    return time.monotonic() - t0


def last(m: mavutil.mavfile, kind: str, timeout_s: float = 1.0):
    msg = pump(m, timeout_s, until=lambda x: x.get_type() == kind)
    assert msg is not None, f"no {kind}"
    return msg
