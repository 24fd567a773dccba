"""Motion-capture wire format: one UDP datagram per frame, binary, little-endian. Pure, no I/O.

Shared by the emulator (``sitl_mock.mocap`` encodes) and the ground station (decodes); the format
is specified in docs/mocap.md. Positions are in the *mocap* frame (z up, see docs/mocap.md), not
NED: converting is the mocap adapter's job.

Layout::

    header (20 bytes)  magic b"DRMC" | version u8 (=1) | flags u8 (=0) | body_count u16 |
                       frame_number u32 | timestamp_us u64
    body (32 bytes)    id u16 | flags u16 (bit 0: tracked) | x, y, z f32 [m] |
                       qw, qx, qy, qz f32 [body FLU -> mocap frame]
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

import numpy as np

__all__ = ["HEADER", "MAGIC", "MAX_BODIES", "VERSION", "FrameHeader", "MocapFrame",
           "decode_frame", "decode_header", "encode_frame"]

MAGIC = b"DRMC"
VERSION = 1
HEADER = struct.Struct("<4sBBHIQ")
"""magic, version, flags, body_count, frame_number, timestamp_us."""
BODY_DTYPE = np.dtype([("id", "<u2"), ("flags", "<u2"), ("pos", "<f4", (3,)),
                       ("quat", "<f4", (4,))])
FLAG_TRACKED = 0x0001
MAX_BODIES = (65507 - HEADER.size) // BODY_DTYPE.itemsize
"""Largest body count that fits one UDP datagram (2046)."""

assert HEADER.size == 20 and BODY_DTYPE.itemsize == 32


@dataclass(frozen=True, slots=True)
class MocapFrame:
    """One mocap frame. Rows are rigid bodies (K of them)."""

    frame_number: int
    """Frame counter, +1 per captured frame (a gap means frames were lost) [u32, wraps]."""
    timestamp_us: int
    """Capture time on the sender's monotonic clock [µs] (sitl_mock: CLOCK_MONOTONIC)."""
    body_id: np.ndarray
    """(K,) int: rigid-body id (sitl_mock: the vehicle's MAVLink system id)."""
    pos_m: np.ndarray
    """(K, 3) position [m; mocap frame, z up]."""
    quat_wxyz: np.ndarray
    """(K, 4) attitude quaternion [w, x, y, z; body FLU -> mocap frame]."""
    tracked: np.ndarray
    """(K,) bool: False when the body was not seen in this frame (pose then meaningless)."""


def encode_frame(frame_number: int, timestamp_us: int, body_id: np.ndarray, pos_m: np.ndarray,
                 quat_wxyz: np.ndarray, tracked: np.ndarray | None = None) -> bytes:
    """Pack one frame. Shapes: body_id (K,), pos_m (K, 3), quat_wxyz (K, 4), tracked (K,)."""
    ids = np.asarray(body_id)
    pos = np.asarray(pos_m, dtype=float)
    quat = np.asarray(quat_wxyz, dtype=float)
    k = ids.shape[0]
    if ids.shape != (k,) or pos.shape != (k, 3) or quat.shape != (k, 4):
        raise ValueError(f"expected body_id (K,), pos_m (K, 3), quat_wxyz (K, 4); got "
                         f"{ids.shape}, {pos.shape}, {quat.shape}")
    if k > MAX_BODIES:
        raise ValueError(f"{k} bodies do not fit one datagram (max {MAX_BODIES})")
    if k and (ids.min() < 0 or ids.max() > 0xFFFF):
        raise ValueError("body ids must be in 0..65535")
    bodies = np.zeros(k, dtype=BODY_DTYPE)
    bodies["id"] = ids
    flags = np.ones(k, bool) if tracked is None else np.asarray(tracked, bool)
    bodies["flags"] = np.where(flags, FLAG_TRACKED, 0)
    bodies["pos"] = pos
    bodies["quat"] = quat
    header = HEADER.pack(MAGIC, VERSION, 0, k, frame_number & 0xFFFFFFFF,
                         timestamp_us & 0xFFFFFFFFFFFFFFFF)
    return header + bodies.tobytes()


@dataclass(frozen=True, slots=True)
class FrameHeader:
    """A datagram's header, checked against the datagram's length."""

    frame_number: int
    timestamp_us: int
    body_count: int


def decode_header(data: bytes) -> FrameHeader:
    """Unpack and check one datagram's header: after it, the datagram holds exactly
    ``body_count`` bodies. Raises ValueError (bad magic, version or length); never crashes."""
    if len(data) < HEADER.size:
        raise ValueError(f"mocap datagram too short: {len(data)} bytes < {HEADER.size}")
    magic, version, _flags, count, frame_number, timestamp_us = HEADER.unpack_from(data)
    if magic != MAGIC:
        raise ValueError(f"bad mocap magic {magic!r}, expected {MAGIC!r}")
    if version != VERSION:
        raise ValueError(f"unsupported mocap wire version {version}, expected {VERSION}")
    expected = HEADER.size + count * BODY_DTYPE.itemsize
    if len(data) != expected:
        raise ValueError(f"mocap datagram has {len(data)} bytes, {count} bodies need {expected}")
    return FrameHeader(frame_number, timestamp_us, count)


def decode_frame(data: bytes) -> MocapFrame:
    """Unpack one datagram. Raises ValueError (bad magic, version or length); never crashes."""
    header = decode_header(data)
    bodies = np.frombuffer(data, dtype=BODY_DTYPE, count=header.body_count, offset=HEADER.size)
    return MocapFrame(frame_number=header.frame_number, timestamp_us=header.timestamp_us,
                      body_id=bodies["id"].astype(np.int64),
                      pos_m=bodies["pos"].astype(np.float64),
                      quat_wxyz=bodies["quat"].astype(np.float64),
                      tracked=(bodies["flags"] & FLAG_TRACKED) != 0)
