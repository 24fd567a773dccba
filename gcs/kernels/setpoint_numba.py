"""The 50 Hz velocity setpoints of a fleet encoded and sent in one compiled call.

drca_common.setpoint_frames encodes K SET_POSITION_TARGET_LOCAL_NED frames with numpy; it stays
the reference (tests/property/test_setpoint_kernel.py: byte for byte). The daemon's tick used it,
then sent each frame through its transport: at 100 vehicles on this machine's 2 shared cores
the encoding took 0.11 ms and the per-frame Python of the sends (the transport layers, asyncio's
``sendto``, the .tlog) as much as the 100 ``send`` syscalls themselves (docs/daemon.md).

:func:`encode_send` does both in one numba call: per frame, a template's bytes with the
sender's system and component ids, its sequence number, the target and the velocity written
in, the X.25 checksum (MAVLink's ``crc_accumulate``) over the covered bytes, then, where the
row has a socket (a connected ``udpout``: Transport.direct_fd), libc's
``send(fd, frame, 65, MSG_DONTWAIT)``. What a row's ``send`` returns is reported as is: 65 sent;
-1 failed (EAGAIN, a pending ICMP error, ...), and the caller sends that frame through its
transport instead (asyncio's path, which queues or reports the error); 0: not sent (no socket),
the caller's to send. :func:`encode_send_rows` is the same call for rows of per-link arrays:
it gathers each row's socket, ids and sequence counter itself (and advances the counter), where
numpy's gathers before the call cost a tick as much as the encoding.

Compiled code is cached like the DRCA kernels' (gcs/kernels/__init__.py sets
``$NUMBA_CACHE_DIR``; ``python -m gcs.kernels`` fills it). gcs.io.mavlink.setpoints'
``SetpointSender`` calls :func:`encode_send_rows`.
"""

from __future__ import annotations

import socket
import sys

import numba
import numpy as np

from drca_common.setpoint_frames import CRC_EXTRA, FRAME, velocity_frames

SIZE = FRAME.itemsize
_PAYLOAD = FRAME.fields["payload"][1]
_FIELDS = FRAME["payload"].fields
SEQ, SYSID, COMPID = (FRAME.fields[name][1] for name in ("seq", "sysid", "compid"))
VX = _PAYLOAD + _FIELDS["vx"][1]
"""Offset of vx; vy and vz follow it (float32, little-endian)."""
TARGET = _PAYLOAD + _FIELDS["target_system"][1]
CRC = FRAME.fields["crc"][1]
TEMPLATE = np.frombuffer(velocity_frames(0, 0, 0, np.zeros(1, np.int64),
                                         np.zeros((1, 3)))[0], np.uint8).copy()
"""One frame of the message with every varying byte zero (the checksum is recomputed)."""
assert VX + 12 <= TARGET < CRC == SIZE - 2

if sys.byteorder != "little":    # the kernel writes float32 in the machine's order
    raise ImportError("gcs.kernels.setpoint_numba: little-endian hosts only (MAVLink's order)")
MSG_DONTWAIT = getattr(socket, "MSG_DONTWAIT", 0x40)
#: libc's ``ssize_t send(int fd, const void *buf, size_t len, int flags)``, bound by name when
#: the kernel is linked (the process has libc loaded), so the compiled code can be cached (a
#: ctypes function pointer would tie it to this process); the buffer passes as an address.
_send = numba.types.ExternalFunction(
    "send", numba.types.intp(numba.types.int32, numba.types.uintp, numba.types.uintp,
                             numba.types.int32))


def _crc_table() -> np.ndarray:
    """MAVLink's ``crc_accumulate`` one byte at a time: crc -> (crc >> 8) ^ T[(byte ^ crc) & 0xFF]
    (the update depends on the low byte of crc ^ byte only, besides the shift)."""
    t = np.arange(256, dtype=np.int64)
    t = (t ^ (t << 4)) & 0xFF
    return ((t << 8) ^ (t << 3) ^ (t >> 4)) & 0xFFFF


CRC_TABLE = _crc_table()


@numba.njit(cache=True)
def _crc(frames: np.ndarray, k: int) -> int:
    """X.25 over frame k's bytes after the start byte up to the checksum, then CRC_EXTRA."""
    crc = 0xFFFF
    for p in range(1, CRC):
        crc = (crc >> 8) ^ CRC_TABLE[(frames[k, p] ^ crc) & 0xFF]
    return (crc >> 8) ^ CRC_TABLE[(CRC_EXTRA ^ crc) & 0xFF]


@numba.njit(cache=True)
def _encode_send(rows: np.ndarray, fds: np.ndarray, seq: np.ndarray, seq_at: np.ndarray,
                 src: np.ndarray, comp: np.ndarray, target: np.ndarray, vel: np.ndarray,
                 frames: np.ndarray, sent: np.ndarray) -> None:
    """Frame k for link ``rows[k]`` (i): the sequence number ``seq[seq_at[i]]``, taken and
    advanced in place (links sharing a counter get successive ones), ids ``src[i]``,
    ``comp[i]``, ``target[i]``, velocity ``vel[k]``; sent on ``fds[i]`` where it is >= 0.
    Bytes are written one by one: a view per frame cost more than its encoding."""
    base = frames.ctypes.data
    vel32 = np.empty(3, np.float32)
    vel_bytes = vel32.view(np.uint8)       # little-endian, as the wire wants (x86, ARM)
    for k in range(rows.shape[0]):
        i = rows[k]
        counter = seq_at[i]
        for p in range(SIZE):
            frames[k, p] = TEMPLATE[p]
        frames[k, SEQ] = seq[counter]
        seq[counter] = (seq[counter] + 1) & 0xFF
        frames[k, SYSID] = src[i]
        frames[k, COMPID] = comp[i]
        frames[k, TARGET] = target[i]
        vel32[0], vel32[1], vel32[2] = vel[k, 0], vel[k, 1], vel[k, 2]
        for p in range(12):
            frames[k, VX + p] = vel_bytes[p]
        crc = _crc(frames, k)
        frames[k, CRC] = crc & 0xFF
        frames[k, CRC + 1] = crc >> 8
        sent[k] = _send(fds[i], base + k * SIZE, SIZE, MSG_DONTWAIT) if fds[i] >= 0 else 0


def _ints(a: np.ndarray) -> np.ndarray:
    """The one signature (C-layout int64) the warm-up compiled: no compile in a tick."""
    return np.ascontiguousarray(a, np.int64)


def encode_send_rows(rows: np.ndarray, fds: np.ndarray, seq: np.ndarray, seq_at: np.ndarray,
                     src_system: np.ndarray, src_component: np.ndarray,
                     target_system: np.ndarray, vel_ned_m_s: np.ndarray
                     ) -> tuple[np.ndarray, np.ndarray]:
    """One frame each for the K links ``rows`` names, in that order, gathered from per-link
    arrays in the compiled call (a tick's numpy gathers cost about as much as the encoding).

    rows: (K,) indices into the per-link arrays fds, seq_at, src_system, src_component,
    target_system (C-layout int64, as gcs.io.mavlink.setpoints keeps them); seq: the counters
    ``seq_at`` points into (int64, C layout, advanced in place: it must be the caller's own
    array, not a converted copy); vel_ned_m_s: (K, 3) [m/s; NED]. Returns what
    :func:`encode_send` does."""
    k = len(rows)
    frames = np.empty((k, SIZE), np.uint8)
    sent = np.empty(k, np.int64)
    if seq.dtype != np.int64 or not seq.flags.c_contiguous:
        raise TypeError("encode_send_rows: seq must be C-layout int64 (it is advanced in place)")
    _encode_send(_ints(rows), _ints(fds), seq, _ints(seq_at), _ints(src_system),
                 _ints(src_component), _ints(target_system),
                 np.ascontiguousarray(vel_ned_m_s, np.float64), frames, sent)
    return frames, sent


def encode_send(fds: np.ndarray, seq: np.ndarray, src_system: np.ndarray,
                src_component: np.ndarray, target_system: np.ndarray,
                vel_ned_m_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """K frames, encoded as :func:`drca_common.setpoint_frames.velocity_frames` encodes them,
    each sent on ``fds[k]`` where it is >= 0 (a connected datagram socket).

    Returns (frames (K, 65) uint8, sent (K,) int64: 65 sent, -1 ``send`` failed, 0 no socket).
    fds, seq, src_system, src_component, target_system: (K,) integers, the last four in
    [0, 255]; vel_ned_m_s: (K, 3) [m/s; NED] (float32 on the wire)."""
    rows = np.arange(len(fds), dtype=np.int64)
    return encode_send_rows(rows, fds, np.array(seq, np.int64), rows, src_system,
                            src_component, target_system, vel_ned_m_s)


def warm_up() -> None:
    """Compile (or load from the cache) before the first tick: one frame, no socket."""
    encode_send(np.full(1, -1), np.zeros(1), np.ones(1), np.ones(1), np.ones(1), np.zeros((1, 3)))
