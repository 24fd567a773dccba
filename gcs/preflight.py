"""Preflight frame check: fly each vehicle a small known motion and check it from mocap.

One vehicle at a time (the others stay on the ground, so no avoidance runs): take off to
``alt_m``, fly a north leg and an east leg at ``speed_m_s`` for ``leg_s`` each, land, disarm,
all through the autopilot's adapter as a mission does. For each leg, the mocap displacement must
point the commanded way (within ``max_angle_deg``) and cover at least half the commanded
distance, and the vehicle's own reported velocity must agree with the mocap one (the seed's
self-velocity bug). A wrong mocap rotation, a wrong vehicle frame or a swapped vehicle id all
fail here, on the ground of the lab, before a mission trusts them.
"""

from __future__ import annotations

import asyncio
import logging
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from gcs.io.mavlink.link import VehicleLink
from gcs.io.mocap import MocapTracker

log = logging.getLogger(__name__)

LEGS = (("north", np.array([1.0, 0.0])), ("east", np.array([0.0, 1.0])))


@dataclass(frozen=True, slots=True)
class LegResult:
    vehicle: int
    leg: str
    moved_ne_m: tuple[float, float]
    angle_deg: float
    velocity_error_m_s: float
    ok: bool
    reason: str


@dataclass(frozen=True, slots=True)
class PreflightOptions:
    alt_m: float = 0.6
    speed_m_s: float = 0.3
    leg_s: float = 1.5
    max_angle_deg: float = 30.0
    max_velocity_error_m_s: float = 0.15
    rate_hz: float = 20.0


async def _stream(link: VehicleLink, vel_ned: np.ndarray, duration_s: float,
                  rate_hz: float, until: Callable[[], bool] | None = None,
                  each: Callable[[], None] | None = None) -> None:
    """Send a velocity setpoint at rate_hz for duration_s, or until ``until()`` is true;
    ``each()`` is called once per setpoint."""
    loop = asyncio.get_running_loop()
    end = loop.time() + duration_s
    while loop.time() < end and not (until and until()):
        link.send_velocity(vel_ned)
        if each is not None:
            each()
        await asyncio.sleep(1.0 / rate_hz)


async def check_vehicle(link: VehicleLink, tracker: MocapTracker, index: int,
                        opts: PreflightOptions, ready_timeout_s: float = 120.0
                        ) -> list[LegResult]:
    """Fly the pattern with one vehicle; returns one result per leg.

    Start, takeoff, landing and disarm go through the vehicle's autopilot adapter, as in a
    mission (docs/autopilots.md): ArduPilot takes off on MAV_CMD_NAV_TAKEOFF and lands on
    MAV_CMD_NAV_LAND, PX4 climbs and descends on the setpoints; both disarm once landed.
    """
    def alt() -> float:
        return float(-tracker.filter.pos_m[index, 2])

    ap = link.autopilot
    for reason in await ap.request_streams(link):
        log.warning("vehicle %d: stream request refused: %s", link.sys_id, reason)
    await ap.wait_ready(link, need_origin=False, timeout_s=ready_timeout_s,
                        progress=lambda line: log.warning("%s", line))
    zero = np.zeros(3)
    await _stream(link, zero, 0.5, opts.rate_hz)
    await ap.takeoff(link, opts.alt_m)
    results = []
    try:
        if ap.takeoff_by_command:           # climbing on its own: no setpoints until there
            await _wait(lambda: alt() > 0.9 * opts.alt_m, 15.0)
        else:
            await _stream(link, np.array([0, 0, -0.5]), 10.0, opts.rate_hz,
                          until=lambda: alt() > opts.alt_m)
        await _stream(link, zero, 1.0, opts.rate_hz)
        for name, direction in LEGS:
            start = tracker.filter.pos_m[index, :2].copy()
            errors: list[float] = []

            def sample(errors: list[float] = errors) -> None:
                reported = link.telemetry.vel_ned_m_s[:2]
                errors.append(float(np.linalg.norm(reported - tracker.filter.vel_m_s[index, :2])))

            vel = np.array([*(opts.speed_m_s * direction), 0.0])
            await _stream(link, vel, opts.leg_s, opts.rate_hz, each=sample)
            await _stream(link, zero, 1.0, opts.rate_hz)
            # measured after the stop: a real velocity loop (t63 0.7-1.4 s) is still moving
            # when the leg's setpoints end
            moved = tracker.filter.pos_m[index, :2] - start
            results.append(_judge(link.sys_id, name, direction, moved,
                                  float(np.median(errors[len(errors) // 2:])), opts))
    finally:
        if ap.land_by_command:
            await ap.land(link)
            await _wait(lambda: alt() < 0.08, 20.0)
        else:
            await _stream(link, np.array([0, 0, 0.4]), 20.0, opts.rate_hz,
                          until=lambda: alt() < 0.08)
        await ap.disarm_landed(link)
    return results


async def _wait(done: Callable[[], bool], timeout_s: float) -> None:
    """Until ``done()`` or ``timeout_s`` (no setpoints meanwhile)."""
    loop = asyncio.get_running_loop()
    end = loop.time() + timeout_s
    while loop.time() < end and not done():
        await asyncio.sleep(0.05)


def _judge(sys_id: int, name: str, direction: np.ndarray, moved: np.ndarray,
           vel_err: float, opts: PreflightOptions) -> LegResult:
    dist = float(np.linalg.norm(moved))
    cos = float(moved @ direction) / dist if dist > 1e-9 else -1.0
    angle = math.degrees(math.acos(max(-1.0, min(1.0, cos))))
    expected = opts.speed_m_s * opts.leg_s
    if angle > opts.max_angle_deg:
        reason = (f"commanded {name}, mocap saw it move {angle:.0f} deg off "
                  f"(check mocap.rotation and the vehicle's frame)")
    elif dist < 0.5 * expected:
        reason = f"moved {dist:.2f} m of the {expected:.2f} m commanded"
    elif vel_err > opts.max_velocity_error_m_s:
        reason = (f"reported velocity differs from mocap by {vel_err:.2f} m/s "
                  f"(a self-velocity bug?)")
    else:
        reason = "ok"
    return LegResult(sys_id, name, (round(float(moved[0]), 3), round(float(moved[1]), 3)),
                     round(angle, 1), round(vel_err, 3), reason == "ok", reason)
