"""Test helper: sitl_mock vehicles and fleet stepped in lockstep with a fake clock, no sockets.

Messages go through real MAVLink bytes (a GCS-side pymavlink encoder, the vehicle's Codec), so
the vehicle sees exactly what it would see from the wire.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
from pymavlink.dialects.v20 import common as mav

from drca_common.mavlink_codec import Codec
from sitl_mock.config import HomeGeo, VehicleConfig
from sitl_mock.fleet import fleet_for
from sitl_mock.vehicle import Msg, Vehicle

NAN = math.nan


class Lockstep:
    """N vehicles, one fake GCS (sysid 245, compid 190)."""

    def __init__(self, *cfgs: VehicleConfig, dt_s: float = 0.01,
                 signing_key: bytes | None = None, seed: int = 0,
                 home: HomeGeo | None = None) -> None:
        self.vehicles = [Vehicle(c, home or HomeGeo(), seed=seed) for c in cfgs]
        self.codecs = [Codec(c.sys_id, signing_key, initial_timestamp=0) for c in cfgs]
        self.fleet = fleet_for([v.real for v in self.vehicles], [c.start_ned_m for c in cfgs])
        self.gcs = mav.MAVLink(None, srcSystem=245, srcComponent=190)
        self.t_s = 0.0
        self.dt_s = dt_s
        self.telemetry: list[list[Msg]] = [[] for _ in cfgs]
        self.log: list[list[tuple[float, Msg]]] = [[] for _ in cfgs]
        """Every telemetry message with its send time (not drained by take)."""

    @property
    def v(self) -> Vehicle:
        """The first vehicle."""
        return self.vehicles[0]

    def pos(self, i: int = 0) -> np.ndarray:
        return self.fleet.state.pos_ned_m[i].copy()

    def vel(self, i: int = 0) -> np.ndarray:
        return self.fleet.state.vel_ned_m_s[i].copy()

    def send_bytes(self, data: bytes, i: int = 0) -> list[Msg]:
        """Feed one datagram to vehicle i; its replies."""
        out: list[Msg] = []
        for msg in self.codecs[i].decode(data):
            out += self.vehicles[i].handle(msg, self.t_s)
        return out

    def send(self, msg: Msg, i: int = 0) -> list[Msg]:
        """Encode msg as the GCS and feed it to vehicle i."""
        data = msg.pack(self.gcs)
        self.gcs.seq = (self.gcs.seq + 1) % 256
        return self.send_bytes(data, i)

    def command(self, command: int, *params: float, i: int = 0,
                target: int | None = None) -> list[Msg]:
        """COMMAND_LONG (unset params NaN, as MAVSDK on PX4)."""
        p = [*params] + [NAN] * (7 - len(params))
        sys_id = self.vehicles[i].sys_id if target is None else target
        return self.send(mav.MAVLink_command_long_message(sys_id, 1, command, 0, *p), i)

    def result(self, command: int, *params: float, i: int = 0) -> int:
        """MAV_RESULT of a COMMAND_LONG."""
        replies = self.command(command, *params, i=i)
        acks = [r for r in replies if r.get_type() == "COMMAND_ACK"]
        assert len(acks) == 1 and acks[0].command == command
        return int(acks[0].result)

    def velocity(self, vn: float, ve: float, vd: float, i: int = 0, frame: int = 1,
                 mask: int = 0x09C7, yaw: float = 0.0) -> list[Msg]:
        """SET_POSITION_TARGET_LOCAL_NED as MAVSDK's set_velocity_ned."""
        return self.send(mav.MAVLink_set_position_target_local_ned_message(
            0, self.vehicles[i].sys_id, 1, frame, mask, 0, 0, 0, vn, ve, vd, 0, 0, 0, yaw, 0), i)

    def run(self, seconds: float, each: Callable[[], object] | None = None,
            every_s: float = 0.05) -> None:
        """Step for `seconds`; call `each` every `every_s` (e.g. to stream setpoints)."""
        steps = round(seconds / self.dt_s)
        stride = max(1, round(every_s / self.dt_s))
        for k in range(steps):
            if each is not None and k % stride == 0:
                each()
            self.step()

    def step(self) -> None:
        vs, f = self.vehicles, self.fleet
        f.step(np.array([v.guidance for v in vs]), np.array([v.flight.armed for v in vs]),
               self.dt_s)
        self.t_s += self.dt_s
        s = f.state
        for i, v in enumerate(vs):
            out = v.tick(self.t_s, self.dt_s, s.pos_ned_m[i].tolist(),
                         s.vel_ned_m_s[i].tolist(), float(f.roll_rad[i]),
                         float(f.pitch_rad[i]), float(f.yaw_rad[i]),
                         float(f.yaw_rate_rad_s[i]), bool(s.on_ground[i]),
                         float(f.thrust_ratio[i]))
            self.telemetry[i] += out
            self.log[i] += [(self.t_s, m) for m in out]

    def take(self, kind: str, i: int = 0) -> list[Msg]:
        """Telemetry of a type sent so far (and forget it)."""
        got = [m for m in self.telemetry[i] if m.get_type() == kind]
        self.telemetry[i] = [m for m in self.telemetry[i] if m.get_type() != kind]
        return got

    def airborne(self, alt_m: float = 2.0, i: int = 0) -> None:
        """Arm, take off to alt_m and settle (flavour-appropriately)."""
        v = self.vehicles[i]
        if v.flavour.name == "px4":
            assert self.result(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1, i=i) == 0
            alt_amsl = v.home_geo.alt_amsl_m + alt_m
            assert self.result(mav.MAV_CMD_NAV_TAKEOFF, *[NAN] * 6, alt_amsl, i=i) == 0
        else:
            assert self.result(mav.MAV_CMD_DO_SET_MODE, 1, 4, i=i) == 0
            assert self.result(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1, i=i) == 0
            assert self.result(mav.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, alt_m, i=i) == 0
        self.run(alt_m / 1.0 + 3.0)
        assert abs(self.pos(i)[2] + alt_m) < 0.15
