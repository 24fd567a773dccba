"""Velocity setpoints for a whole fleet as MAVLink 2 frames, encoded with numpy in one pass.

The daemon sends SET_POSITION_TARGET_LOCAL_NED (velocity only, LOCAL_NED) to every vehicle at
every tick. pymavlink packs one message at a time in Python (about 15 µs each: 1.5 ms of the
tick at 100 vehicles); here K frames are one structured array. The frame checksum (X.25,
CRC-16/MCRF4XX) is linear over GF(2) in the bytes it covers, so it is a table lookup per byte
position XORed together: ``crc = C0 ^ xor_p T[p, byte_p]``, with T built once at import by
propagating each byte value through the zero bytes after it (vectorized over the 256 values).

Unsigned frames only: a signed link (one SHA-256 and a timestamp per frame) packs through
pymavlink (:meth:`drca_common.mavlink_codec.Codec.encode_one`). The payload is never truncated:
its last byte, coordinate_frame = MAV_FRAME_LOCAL_NED (1), is not zero.
"""

from __future__ import annotations

import numpy as np
from pymavlink.dialects.v20 import common as mav

MSG_ID = mav.MAVLINK_MSG_ID_SET_POSITION_TARGET_LOCAL_NED
CRC_EXTRA = mav.MAVLink_set_position_target_local_ned_message.crc_extra
#: type_mask: velocity only (position, acceleration, yaw and yaw rate ignored).
MASK_VELOCITY = 0b0000_1101_1100_0111
PAYLOAD = np.dtype([("time_boot_ms", "<u4"), ("x", "<f4"), ("y", "<f4"), ("z", "<f4"),
                    ("vx", "<f4"), ("vy", "<f4"), ("vz", "<f4"), ("afx", "<f4"), ("afy", "<f4"),
                    ("afz", "<f4"), ("yaw", "<f4"), ("yaw_rate", "<f4"), ("type_mask", "<u2"),
                    ("target_system", "u1"), ("target_component", "u1"),
                    ("coordinate_frame", "u1")])
FRAME = np.dtype([("stx", "u1"), ("len", "u1"), ("incompat", "u1"), ("compat", "u1"),
                  ("seq", "u1"), ("sysid", "u1"), ("compid", "u1"), ("msgid", "u1", (3,)),
                  ("payload", PAYLOAD), ("crc", "<u2")])
#: Bytes the checksum covers: the header after the start byte, the payload, CRC_EXTRA.
_COVERED = FRAME.itemsize - 1 - 2 + 1
assert PAYLOAD.itemsize == 53 and FRAME.itemsize == 65


def _accumulate(crc: np.ndarray, byte: np.ndarray) -> np.ndarray:
    """One X.25 step (MAVLink's crc_accumulate), vectorized; uint32 arrays."""
    tmp = (byte ^ crc) & 0xFF
    tmp = (tmp ^ (tmp << 4)) & 0xFF
    out: np.ndarray = ((crc >> 8) ^ (tmp << 8) ^ (tmp << 3) ^ (tmp >> 4)) & 0xFFFF
    return out


def _tables() -> tuple[int, np.ndarray]:
    """(C0, T (L, 256)): the checksum of L covered bytes is C0 ^ xor_p T[p, byte_p]."""
    zero = np.zeros(1, np.uint32)
    table = np.zeros((_COVERED, 256), np.uint32)
    column = _accumulate(np.zeros(256, np.uint32), np.arange(256, dtype=np.uint32))
    for p in range(_COVERED - 1, -1, -1):        # byte p is followed by L-1-p zero bytes
        table[p] = column
        column = _accumulate(column, np.zeros(256, np.uint32))
    init = np.full(1, 0xFFFF, np.uint32)
    for _ in range(_COVERED):
        init = _accumulate(init, zero)
    return int(init[0]), table.astype(np.uint16)


_C0, _TABLE = _tables()
_POSITIONS = np.arange(_COVERED)


def velocity_frames(src_system: int | np.ndarray, src_component: int | np.ndarray,
                    seq: int | np.ndarray, target_system: np.ndarray,
                    vel_ned_m_s: np.ndarray) -> list[bytes]:
    """K unsigned MAVLink 2 SET_POSITION_TARGET_LOCAL_NED frames; target component 1,
    time_boot_ms 0: exactly what pymavlink packs for the same message and sender.

    src_system, src_component, seq: the senders' (scalars or (K,): frames for several links at
    once; an int seq numbers the frames seq, seq + 1, ... mod 256). target_system: (K,)
    [1, 255]. vel_ned_m_s: (K, 3) [m/s; NED] (float32 on the wire).
    """
    k = len(target_system)
    frames = np.zeros(k, FRAME)
    frames["stx"], frames["len"] = mav.PROTOCOL_MARKER_V2, PAYLOAD.itemsize
    frames["seq"] = (seq + np.arange(k)) % 256 if isinstance(seq, int) else seq
    frames["sysid"], frames["compid"] = src_system, src_component
    frames["msgid"] = (MSG_ID & 0xFF, (MSG_ID >> 8) & 0xFF, MSG_ID >> 16)
    payload = frames["payload"]
    vel = np.asarray(vel_ned_m_s, np.float32)
    payload["vx"], payload["vy"], payload["vz"] = vel[:, 0], vel[:, 1], vel[:, 2]
    payload["type_mask"] = MASK_VELOCITY
    payload["target_system"] = target_system
    payload["target_component"] = mav.MAV_COMP_ID_AUTOPILOT1
    payload["coordinate_frame"] = mav.MAV_FRAME_LOCAL_NED
    raw = frames.view(np.uint8).reshape(k, FRAME.itemsize)
    covered = np.empty((k, _COVERED), np.intp)
    covered[:, :-1] = raw[:, 1:-2]
    covered[:, -1] = CRC_EXTRA
    frames["crc"] = np.bitwise_xor.reduce(_TABLE[_POSITIONS, covered], axis=1) ^ _C0
    data = frames.tobytes()
    size = FRAME.itemsize
    return [data[i:i + size] for i in range(0, k * size, size)]
