"""Datagram case classes for bench/fuzz.py: MAVLink and mocap datagrams into the receive path.

Each case is one hostile datagram fed, in-process and without sockets, through the same code the
daemon runs on a datagram: for MAVLink the transport's decoder, routing, peer lock and target
check, then the vehicle link's handlers, then the state fusion's plausibility gate; for mocap the
tracker's decoder, clock check and body gate. Genuine traffic runs between cases, so the state
is a flying vehicle's. Outcomes: ``accepted`` (the datagram reached state and the state is
sane), ``rejected`` (dropped or refused on the way, counted), ``bad_message`` (the state the tick
would fly on became non-finite or implausible: the failure this bench exists to find),
``traceback`` (an exception escaped), ``slow``, ``memory``.
"""

from __future__ import annotations

import math
import random
from collections.abc import Iterator
from pathlib import Path

import numpy as np
from pymavlink.dialects.v20 import common as mav

from bench.fuzz import Case, CaseClass, Result, timed
from drca_common.mavlink_codec import Codec
from drca_common.mocap_wire import encode_frame
from gcs.core.fleet_state import StateFusion
from gcs.core.plausibility import Plausibility
from gcs.io.mavlink.link import VehicleLink
from gcs.io.mavlink.transport import MAV_COMP_ID_MISSIONPLANNER, UdpTransport, _Datagrams
from gcs.io.mocap import MocapTracker
from gcs.settings import MocapSettings, VehicleSettings

ABSURD = (math.nan, math.inf, -math.inf, 1e30, -1e30, 3e38, -3e38, 1e9)
PEER = ("127.0.0.1", 14551)
GATE = Plausibility()


def _damaged(rng: random.Random, kind: str, real: bytes) -> bytes | None:
    """The "random", "truncated" and "bitflip" cases of a genuine datagram; None otherwise."""
    if kind == "random":
        return rng.randbytes(rng.randint(1, 280))
    if kind == "truncated":
        return real[: rng.randint(1, len(real) - 1)]
    if kind == "bitflip":
        buf = bytearray(real)
        for _ in range(rng.randint(1, 4)):
            buf[rng.randrange(len(buf))] ^= 1 << rng.randrange(8)
        return bytes(buf)
    return None


class MavlinkFuzz(CaseClass):
    name = "mavlink"
    default_cases = 50_000
    description = ("one datagram each into a udpin transport locked to vehicle 1's peer: random "
                   "bytes, truncated or bit-flipped genuine frames, well-formed LOCAL_POSITION_NED "
                   "with NaN/inf/1e30 fields, frames from other system ids or other addresses, "
                   "COMMAND_ACKs for other ground stations; then the state fusion's gate")

    def __init__(self, workdir: Path) -> None:
        super().__init__(workdir)
        gcs = lambda: Codec(255, None, component=MAV_COMP_ID_MISSIONPLANNER)  # noqa: E731
        self.transport = UdpTransport("udpin:127.0.0.1:14550", "127.0.0.1", 14550, codec=gcs(),
                                      new_decoder=gcs, tlog=None, outbound=False)
        self.link = VehicleLink(VehicleSettings(1, "udpin:127.0.0.1:14550"), self.transport,
                                now_s=lambda: self.now_s)
        self.transport.attach(1, self.link._on_message, self.link.stats)
        self.protocol = _Datagrams(self.transport)
        self.vehicle = mav.MAVLink(None, srcSystem=1, srcComponent=1)
        self.fusion = StateFusion(1, d_sep_m=1.0)
        self.now_s = 0.0
        self._genuine(heartbeat=True)

    def _genuine(self, heartbeat: bool = False) -> bytes:
        self.now_s += 0.02
        t = self.now_s
        msg = (mav.MAVLink_heartbeat_message(mav.MAV_TYPE_QUADROTOR, mav.MAV_AUTOPILOT_PX4, 0, 0,
                                             mav.MAV_STATE_ACTIVE, 3) if heartbeat else
               mav.MAVLink_local_position_ned_message(int(t * 1e3), 0.5 * t % 5, 1.0, -1.0,
                                                      0.5, 0.0, 0.0))
        data = msg.pack(self.vehicle)
        self.protocol.datagram_received(data, PEER)
        return data

    def alive(self) -> bool:
        """The genuine frames between the cases still reach state: the vehicle is fresh."""
        self._genuine()
        return bool(self._fuse().fresh[0])

    def _fuse(self):
        tel = self.link.telemetry
        return self.fusion.fuse(
            self.now_s, mocap_pos=np.zeros((1, 3)), mocap_vel=np.zeros((1, 3)),
            mocap_age_s=np.array([np.inf]), mocap_timeout_s=0.1, tel_pos=tel.pos_ned_m[None],
            tel_vel=tel.vel_ned_m_s[None], tel_age_s=np.array([self.now_s - tel.position_t_s]),
            tel_timeout_s=0.3, link_up=np.array([True]))

    def cases(self, n: int, seed: int) -> Iterator[Case]:
        rng = random.Random(seed)
        other = mav.MAVLink(None, srcSystem=1, srcComponent=1)
        for _ in range(n):
            real = self._genuine(heartbeat=rng.random() < 0.05)
            kind = rng.choice(("random", "truncated", "bitflip", "absurd_position",
                               "absurd_velocity", "other_system", "foreign_ack"))
            if (damaged := _damaged(rng, kind, real)) is not None:
                data = damaged
            elif kind == "other_system":
                spoof = mav.MAVLink(None, srcSystem=rng.choice((2, 3, 254)), srcComponent=1)
                data = mav.MAVLink_local_position_ned_message(0, 1e30, 0, 0, 0, 0, 0).pack(spoof)
            elif kind == "foreign_ack":
                data = mav.MAVLink_command_ack_message(
                    mav.MAV_CMD_DO_SET_MODE, mav.MAV_RESULT_DENIED, 0, 0,
                    rng.choice((1, 7, 254)), rng.choice((1, 42))).pack(other)
            else:
                fields = [rng.uniform(-3, 3), rng.uniform(-3, 3), -1.0, 0.5, 0.0, 0.0]
                slot = rng.randrange(3) + (3 if kind == "absurd_velocity" else 0)
                fields[slot] = rng.choice(ABSURD)
                data = mav.MAVLink_local_position_ned_message(0, *fields).pack(other)
            yield Case(kind, data)

    def run(self, case: Case) -> Result:
        def one() -> tuple[str, str]:
            before = (self.link.stats.received, self.fusion.rejected_telemetry.sum())
            try:
                self.now_s += 0.001
                self.protocol.datagram_received(case.data, PEER)
                snap = self._fuse()
            except Exception as exc:  # the point is to count them
                return "traceback", f"{type(exc).__name__}: {exc}"[:300]
            fresh = snap.fresh
            if not GATE.sample_ok(snap.pos_ned_m[fresh], snap.vel_ned_m_s[fresh]).all():
                return "bad_message", f"fused state {snap.pos_ned_m} {snap.vel_ned_m_s}"
            used = self.link.stats.received > before[0] \
                and self.fusion.rejected_telemetry.sum() == before[1]
            return ("accepted" if used else "rejected"), ""
        return timed(case, one)


class MocapFuzz(CaseClass):
    name = "mocap"
    default_cases = 50_000
    description = ("one datagram each into the mocap tracker of two flying bodies: random bytes, "
                   "truncated or bit-flipped genuine frames, frames stamped up to an hour ahead "
                   "or behind, bodies at NaN or 1e30 m, unknown body ids; then the tracker's "
                   "state of every fresh body")

    def __init__(self, workdir: Path) -> None:
        super().__init__(workdir)
        self.now_s = 100.0
        self.tracker = MocapTracker([1, 2], MocapSettings(), lambda: self.now_s)
        self.k = 0

    def alive(self) -> bool:
        """The genuine frames between the cases still track both bodies."""
        return bool((self.tracker.age_s() <= 0.1).all())

    def _genuine(self) -> bytes:
        self.k += 1
        self.now_s += 0.009     # with the case's 1 ms: the receiver's clock keeps the sender's
        t = self.k * 0.01
        data = encode_frame(self.k, self.k * 10_000, np.array([1, 2]),
                            np.array([[0.5 * t % 5, 1.0, 1.0], [-1.0, 0.3 * t % 5, 1.0]]),
                            np.tile([1.0, 0.0, 0.0, 0.0], (2, 1)))
        self.tracker.feed(data)
        return data

    def cases(self, n: int, seed: int) -> Iterator[Case]:
        rng = random.Random(seed)
        for _ in range(n):
            real = self._genuine()
            kind = rng.choice(("random", "truncated", "bitflip", "future", "past",
                               "absurd_position", "unknown_body"))
            if (damaged := _damaged(rng, kind, real)) is not None:
                data = damaged
            else:
                stamp = self.k * 10_000
                pos = np.array([[0.0, 1.0, 1.0], [-1.0, 0.0, 1.0]])
                ids = np.array([1, 2])
                if kind == "future":
                    stamp += rng.randint(100_000, 3600 * 1_000_000)
                elif kind == "past":
                    stamp = max(0, stamp - rng.randint(300_000, 3600 * 1_000_000))
                elif kind == "absurd_position":
                    pos[rng.randrange(2), rng.randrange(3)] = rng.choice(ABSURD)
                else:
                    ids = np.array([rng.randint(3, 65535), 1])
                data = encode_frame(self.k, stamp, ids, pos, np.tile([1.0, 0, 0, 0], (2, 1)))
            yield Case(kind, data)

    def run(self, case: Case) -> Result:
        def one() -> tuple[str, str]:
            tracker = self.tracker
            before = tracker.rx_t_s.copy()
            self.now_s += 0.001
            try:
                tracker.feed(case.data)
            except Exception as exc:  # the point is to count them
                return "traceback", f"{type(exc).__name__}: {exc}"[:300]
            fresh = tracker.age_s() <= 0.1
            pos, vel = tracker.filter.pos_m[fresh], tracker.filter.vel_m_s[fresh]
            if not GATE.sample_ok(pos, vel).all():
                return "bad_message", f"tracked state {pos} {vel}"
            used = bool((tracker.rx_t_s != before).any())
            return ("accepted" if used else "rejected"), ""
        return timed(case, one)


DATAGRAM_CLASSES: list[type[CaseClass]] = [MavlinkFuzz, MocapFuzz]
