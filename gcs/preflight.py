"""Preflight frame check: fly each vehicle a small known motion and check it from mocap.

One vehicle at a time (the others stay on the ground, so no avoidance runs): arm in offboard,
climb to ``alt_m``, fly a north leg and an east leg at ``speed_m_s`` for ``leg_s`` each, descend,
disarm. For each leg, the mocap displacement must point the commanded way (within
``max_angle_deg``) and cover at least half the commanded distance, and the vehicle's own reported
velocity must agree with the mocap one (the seed's self-velocity bug). A wrong mocap rotation,
a wrong vehicle frame or a swapped vehicle id all fail here, on the ground of the lab, before a
mission trusts them.
"""

from __future__ import annotations

import asyncio
import math
from dataclasses import dataclass

import numpy as np

from gcs.io.mavlink.link import VehicleLink
from gcs.io.mocap import MocapTracker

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
                  rate_hz: float, until=None, each=None) -> None:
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
                        opts: PreflightOptions) -> list[LegResult]:
    """Fly the pattern with one vehicle; returns one result per leg."""
    def alt() -> float:
        return float(-tracker.filter.pos_m[index, 2])

    zero = np.zeros(3)
    await _stream(link, zero, 0.5, opts.rate_hz)
    await link.set_offboard()
    await link.arm(True)
    results = []
    try:
        await _stream(link, np.array([0, 0, -0.5]), 8.0, opts.rate_hz,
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
            moved = tracker.filter.pos_m[index, :2] - start
            await _stream(link, zero, 1.0, opts.rate_hz)
            results.append(_judge(link.sys_id, name, direction, moved,
                                  float(np.median(errors[len(errors) // 2:])), opts))
    finally:
        await _stream(link, np.array([0, 0, 0.4]), 10.0, opts.rate_hz,
                      until=lambda: alt() < 0.08)
        await _stream(link, zero, 0.5, opts.rate_hz)
        await link.arm(False)
    return results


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
