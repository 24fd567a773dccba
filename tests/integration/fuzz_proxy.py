"""Hostile proxies for the fuzz tests: they forward a real link and add an attacker's traffic.

``MavlinkFuzzProxy`` sits between the daemon and one sitl-mock vehicle. Towards the daemon it
adds, after a share of the vehicle's datagrams, one hostile datagram: random bytes, a truncated
or bit-flipped copy of the real one, or a well-formed frame from the vehicle's own system id
with absurd content (NaN, inf, 1e30 positions and velocities; COMMAND_ACK DENIED addressed to
another system). Towards the vehicle it decodes every setpoint the daemon sends, so the test can
check that none was non-finite or absurd. ``MocapFuzzProxy`` does the same to the mocap feed
(frames stamped an hour ahead, bodies at 1e30 m, garbage) and drops the feed in bursts, so the
daemon flies alternately on mocap and on the (fuzzed) telemetry.
"""

from __future__ import annotations

import math
import random
from collections import Counter

import numpy as np
from pymavlink.dialects.v20 import common as mav

from drca_common.mocap_wire import decode_frame, encode_frame
from tests.integration.udp_proxy import UdpProxy

ABSURD = (math.nan, math.inf, -math.inf, 1e30, -1e30, 3e38)


class MavlinkFuzzProxy(UdpProxy):
    def __init__(self, target_port: int, sys_id: int, seed: int, share: float = 0.3) -> None:
        super().__init__(target_port)
        self.sys_id = sys_id
        self.rng = random.Random(seed)
        self.share = share
        self.sent = Counter()
        """Hostile datagrams sent, by class."""
        self.setpoints: list[tuple[float, float, float, float, float, float]] = []
        """Every SET_POSITION_TARGET_LOCAL_NED the daemon sent: (vx, vy, vz, afx, afy, afz)."""
        self._attacker = mav.MAVLink(None, srcSystem=sys_id, srcComponent=1)
        self._attacker.robust_parsing = True
        self._reader = mav.MAVLink(None)
        self._reader.robust_parsing = True

    def _from_client(self, data: bytes, addr) -> None:
        for msg in self._reader.parse_buffer(data) or []:
            if msg.get_type() == "SET_POSITION_TARGET_LOCAL_NED":
                self.setpoints.append((msg.vx, msg.vy, msg.vz, msg.afx, msg.afy, msg.afz))
        super()._from_client(data, addr)

    def _from_server(self, data: bytes, addr) -> None:
        super()._from_server(data, addr)
        if self.forwarding and self.client_addr is not None and self.rng.random() < self.share:
            kind, payload = self._hostile(data)
            self.sent[kind] += 1
            assert self.front is not None
            self.front.sendto(payload, self.client_addr)

    def _hostile(self, real: bytes) -> tuple[str, bytes]:
        rng = self.rng
        kind = rng.choice(("random", "truncated", "bitflip", "absurd_position",
                           "absurd_velocity", "foreign_ack"))
        if kind == "random":
            return kind, rng.randbytes(rng.randint(1, 300))
        if kind == "truncated":
            return kind, real[: rng.randint(1, max(1, len(real) - 1))]
        if kind == "bitflip":
            buf = bytearray(real)
            for _ in range(rng.randint(1, 4)):
                buf[rng.randrange(len(buf))] ^= 1 << rng.randrange(8)
            return kind, bytes(buf)
        if kind == "foreign_ack":    # DENIED, addressed to another ground station
            msg = mav.MAVLink_command_ack_message(
                rng.choice((mav.MAV_CMD_DO_SET_MODE, mav.MAV_CMD_COMPONENT_ARM_DISARM,
                            mav.MAV_CMD_NAV_LAND)),
                mav.MAV_RESULT_DENIED, 0, 0, rng.choice((1, 7, 254)), rng.choice((1, 42)))
            return kind, msg.pack(self._attacker)
        pos = [rng.uniform(-3, 3), rng.uniform(-3, 3), -1.0]
        vel = [rng.uniform(-1, 1), rng.uniform(-1, 1), 0.0]
        target = pos if kind == "absurd_position" else vel
        target[rng.randrange(3)] = rng.choice(ABSURD)
        msg = mav.MAVLink_local_position_ned_message(0, *pos, *vel)
        return kind, msg.pack(self._attacker)

    def max_setpoint(self) -> tuple[float, bool]:
        """Largest |component| of any setpoint sent (NaN fields the mask ignores skipped), and
        whether every used field was finite."""
        if not self.setpoints:
            return 0.0, True
        arr = np.array(self.setpoints, dtype=float)
        vel = arr[:, :3]                  # the daemon's velocity path fills these
        return float(np.abs(vel).max()), bool(np.isfinite(vel).all())


class MocapFuzzProxy(UdpProxy):
    def __init__(self, target_port: int, seed: int, share: float = 0.05,
                 burst_s: float = 0.6) -> None:
        super().__init__(target_port)
        self.rng = random.Random(seed)
        self.share = share
        self.burst_s = burst_s
        self.sent = Counter()
        self._t0: float | None = None

    def _from_client(self, data: bytes, addr) -> None:
        import asyncio

        now = asyncio.get_running_loop().time()
        self._t0 = now if self._t0 is None else self._t0
        if not self.forwarding or self.back is None:
            return
        # every other burst_s window the feed is gone: the daemon falls back to telemetry
        if int((now - self._t0) / self.burst_s) % 4 == 3:
            self.sent["dropped"] += 1
            return
        self.back.sendto(data)
        if self.rng.random() < self.share:
            kind, payload = self._hostile(data)
            self.sent[kind] += 1
            self.back.sendto(payload)

    def _hostile(self, real: bytes) -> tuple[str, bytes]:
        rng = self.rng
        kind = rng.choice(("future", "absurd_position", "garbage"))
        if kind == "garbage":
            return kind, rng.randbytes(rng.randint(1, 200))
        frame = decode_frame(real)
        pos = frame.pos_m.copy()
        stamp = frame.timestamp_us
        if kind == "future":
            stamp += 3600 * 1_000_000
        else:
            pos[rng.randrange(len(pos)), rng.randrange(3)] = rng.choice((1e30, -1e30, 3e38))
        return kind, encode_frame(frame.frame_number, stamp, frame.body_id, pos,
                                  frame.quat_wxyz, frame.tracked)
