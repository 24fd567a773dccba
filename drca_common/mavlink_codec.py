"""pymavlink used only as a bytes <-> message codec for one MAVLink node (sans I/O), with signing.

Shared by the ground station (system 255, component 190) and sitl_mock's vehicles (component 1).

One datagram is parsed on its own (``decode``): the parser is reset first, so a truncated frame
never eats the start of the next datagram. A node that reads only some messages names their ids
(``decode_ids``): a datagram that is whole frames is cut into them by their headers; frames of
other ids are passed on as :class:`RawFrame` (routed, logged, counted, never unpacked; their CRC
is not checked), which saves the full decode of the streams nobody reads (most of a PX4's 23
default streams), and the others go straight to pymavlink's frame decoder (CRC and length
checked), not through its byte-at-a-time parser. With signing
on, every frame is decoded and checked. A byte stream (TCP, serial) is parsed with
``decode_stream`` by one Codec per connection: a frame split across reads is kept until its end
arrives. Nothing raises: bad bytes are counted in :class:`CodecStats`.
"""

from __future__ import annotations

import time
from collections.abc import Iterable, Iterator
from dataclasses import dataclass

import numpy as np
from pymavlink.dialects.v20 import common as mav

from drca_common import setpoint_frames
from drca_common.frame_pack import pack_unsigned

SIGNING_EPOCH_UNIX_S = 1420070400
"""MAVLink signing timestamps count 10 µs units since 2015-01-01 00:00 UTC."""


@dataclass(slots=True)
class CodecStats:
    """Receive counters of one node's codec."""

    datagrams: int = 0
    messages: int = 0
    bad_datagrams: int = 0
    """Datagrams that held at least one malformed, truncated or garbage frame."""
    bad_frames: int = 0
    unknown_messages: int = 0
    """Well-formed frames of a message id the common dialect does not know."""
    signing_refused: int = 0
    """Frames refused because signing is on and they were unsigned or badly signed."""
    bad_signature: int = 0
    """Of those, frames that carried a wrong signature (or a replayed timestamp)."""
    raw_frames: int = 0
    """Frames of an id outside ``decode_ids``, passed on undecoded (:class:`RawFrame`)."""


V2_MAGIC, V1_MAGIC = 0xFD, 0xFE
V2_HEADER_LEN, V1_HEADER_LEN, CRC_LEN, SIGNATURE_LEN = 10, 6, 2, 13
INCOMPAT_SIGNED = 0x01


class RawFrame:
    """A well-framed frame of a message id the node does not decode: what routing, the peer
    lock, the tlog and the counters need, from its header (the payload is never read)."""

    __slots__ = ("_buf", "_src_component", "_src_system")
    target_system = None
    """Unknown without the payload: taken as addressed to everyone."""

    def __init__(self, buf: bytes, src_system: int, src_component: int) -> None:
        self._buf, self._src_system, self._src_component = buf, src_system, src_component

    def get_type(self) -> str:
        return "RAW"

    def get_srcSystem(self) -> int:      # pymavlink's message interface
        return self._src_system

    def get_srcComponent(self) -> int:
        return self._src_component

    def get_msgbuf(self) -> bytes:
        return self._buf


def split_frames(data: bytes) -> list[tuple[int, int, int, int, int]] | None:
    """(start, end, msg_id, src_system, src_component) of each frame of ``data`` by its header,
    or None unless ``data`` is exactly a sequence of whole v1/v2 frames."""
    frames, pos, size = [], 0, len(data)
    while pos < size:
        magic = data[pos]
        if magic == V2_MAGIC and pos + V2_HEADER_LEN <= size:
            end = pos + V2_HEADER_LEN + data[pos + 1] + CRC_LEN
            if data[pos + 2] & INCOMPAT_SIGNED:
                end += SIGNATURE_LEN
            msg_id = data[pos + 7] | data[pos + 8] << 8 | data[pos + 9] << 16
            src = (data[pos + 5], data[pos + 6])
        elif magic == V1_MAGIC and pos + V1_HEADER_LEN <= size:
            end = pos + V1_HEADER_LEN + data[pos + 1] + CRC_LEN
            msg_id, src = data[pos + 5], (data[pos + 3], data[pos + 4])
        else:
            return None
        if end > size:
            return None
        frames.append((pos, end, msg_id, *src))
        pos = end
    return frames


def signing_timestamp_now() -> int:
    """Current MAVLink signing timestamp (wall clock) [10 µs]."""
    return int(max(0.0, time.time() - SIGNING_EPOCH_UNIX_S) * 100_000)


def _refuse_unsigned(_mav: mav.MAVLink, _msg_id: int) -> bool:
    return False


class SeqCounters:
    """The outgoing sequence numbers of several codecs, one int64 each in :attr:`seq`, so that
    a batch encoder (gcs.io.mavlink.setpoints) reads and advances them all at once."""

    def __init__(self, capacity: int = 1024) -> None:
        self.seq = np.zeros(capacity, np.int64)
        self.used = 0

    def take_row(self) -> int | None:
        """A row of its own for one more codec (None when full: that codec counts alone)."""
        if self.used == len(self.seq):
            return None
        self.used += 1
        return self.used - 1


class _CountedNode(mav.MAVLink):  # type: ignore[misc]
    """pymavlink's node with its ``seq`` kept in a row of a :class:`SeqCounters`."""

    def __init__(self, counters: SeqCounters, row: int, *args: object, **kwargs: object) -> None:
        self._counters, self._row = counters.seq, row
        super().__init__(*args, **kwargs)

    @property
    def seq(self) -> int:
        return int(self._counters[self._row])

    @seq.setter
    def seq(self, value: int) -> None:
        self._counters[self._row] = value


class Codec:
    """Encoder and decoder for one node (system id, component: 1 = autopilot, 190 = GCS).

    ``counters``: keep the outgoing sequence number in a row of these (``seq_row``)."""

    def __init__(self, sys_id: int, signing_key: bytes | None = None,
                 initial_timestamp: int | None = None,
                 component: int = mav.MAV_COMP_ID_AUTOPILOT1,
                 decode_ids: frozenset[int] | None = None,
                 counters: SeqCounters | None = None) -> None:
        row = None if counters is None else counters.take_row()
        self.seq_row: tuple[SeqCounters, int] | None = None
        """(counters, row) holding this codec's sequence number, or None (its own)."""
        if counters is None or row is None:
            self.mav = mav.MAVLink(None, srcSystem=sys_id, srcComponent=component)
        else:
            self.seq_row = (counters, row)
            self.mav = _CountedNode(counters, row, None, srcSystem=sys_id,
                                    srcComponent=component)
        self.mav.robust_parsing = True
        self.stats = CodecStats()
        self.decode_ids = decode_ids if signing_key is None else None
        """Message ids decoded in full (None: all); the others become RawFrames."""
        self.signs = signing_key is not None
        """Outgoing frames are signed (each packs through :meth:`encode_one`)."""
        if signing_key is not None:
            signing = self.mav.signing
            signing.secret_key = bytes(signing_key)
            signing.sign_outgoing = True
            signing.allow_unsigned_callback = _refuse_unsigned
            signing.link_id = 0
            signing.timestamp = (signing_timestamp_now() if initial_timestamp is None
                                 else initial_timestamp)

    def _reset_parser(self) -> None:
        m = self.mav
        m.buf = bytearray()
        m.buf_index = 0
        m.expected_length = mav.HEADER_LEN_V1 + 2
        m.have_prefix_error = False

    def decode(self, data: bytes) -> list[mav.MAVLink_message | RawFrame]:
        """Messages in one datagram; malformed parts are counted and dropped. Frames of ids
        outside ``decode_ids`` come as RawFrames (a datagram that is not whole frames is
        decoded in full, so its garbage is counted as before)."""
        self.stats.datagrams += 1
        ids = self.decode_ids
        frames = None if ids is None else split_frames(data)
        if ids is None or frames is None:
            return self._decode_datagram(data)
        stats, decode = self.stats, self.mav.decode
        out: list[mav.MAVLink_message | RawFrame] = []
        bad = 0
        for start, end, msg_id, src_system, src_component in frames:
            if msg_id not in ids:
                out.append(RawFrame(data[start:end], src_system, src_component))
                stats.raw_frames += 1
                continue
            # framed by its header already: pymavlink's decode checks length and CRC (what
            # its byte-at-a-time parser would do next, at half the cost), and the incompat
            # bits are checked as that parser does
            if data[start] == V2_MAGIC and data[start + 2] & ~INCOMPAT_SIGNED:
                bad += 1
                continue
            try:
                out.append(decode(bytearray(data[start:end])))
            except Exception:       # MAVError, or anything pymavlink did not foresee
                bad += 1
                continue
            stats.messages += 1
        if bad:
            stats.bad_datagrams += 1
            stats.bad_frames += bad
        return out

    def _decode_datagram(self, data: bytes) -> list[mav.MAVLink_message]:
        self._reset_parser()
        out = self._decode(data, datagram=True)
        self._reset_parser()
        return out

    def decode_stream(self, data: bytes) -> list[mav.MAVLink_message]:
        """Messages completed by one read of a byte stream; a frame's unfinished tail is kept
        for the next read (a Codec per connection: reset it when the connection is new)."""
        self.stats.datagrams += 1
        return self._decode(data, datagram=False)

    def _decode(self, data: bytes, *, datagram: bool) -> list[mav.MAVLink_message]:
        stats = self.stats
        bad = 0
        out = []
        try:
            for msg in self._frames(data):
                kind = msg.get_type()
                if kind == "BAD_DATA":
                    if getattr(msg, "reason", "") == "Invalid signature":
                        stats.signing_refused += 1
                    else:
                        bad += 1
                elif kind.startswith("UNKNOWN"):
                    stats.unknown_messages += 1
                else:
                    out.append(msg)
        except Exception:  # pymavlink should not raise in robust mode; never let it crash us
            bad += 1
            self._reset_parser()
        if datagram and self.mav.buf_len() > 0:  # a truncated frame at the end of the datagram
            bad += 1
        if bad:
            stats.bad_datagrams += 1
            stats.bad_frames += bad
        stats.messages += len(out)
        return out

    def _frames(self, data: bytes) -> Iterator[mav.MAVLink_message]:
        """Frames of one datagram. With signing, a badly signed frame does not move the
        stream's replay timestamp (pymavlink stores it before checking the signature, so a
        forged frame could otherwise lock out the real sender)."""
        signing = self.mav.signing
        chunk = data
        while True:
            if signing.secret_key is None:
                msg = self.mav.parse_char(chunk)
            else:
                before, badsig = dict(signing.stream_timestamps), signing.badsig_count
                msg = self.mav.parse_char(chunk)
                if signing.badsig_count != badsig:
                    self.stats.bad_signature += signing.badsig_count - badsig
                    signing.stream_timestamps.clear()
                    signing.stream_timestamps.update(before)
            chunk = b""
            if msg is None:
                return
            yield msg

    def encode_one(self, msg: mav.MAVLink_message) -> bytes:
        """One packed (and, with a key, signed) frame; an unsigned one is packed by
        drca_common.frame_pack (the same bytes as pymavlink's, several times faster)."""
        m = self.mav
        if m.signing.sign_outgoing:
            data: bytes = msg.pack(m)
        else:
            data = pack_unsigned(msg, m.seq, m.srcSystem, m.srcComponent)
        m.seq = (m.seq + 1) % 256
        return data

    def take_seq(self) -> int:
        """The next sequence number, as :meth:`encode_one` would use it (for a frame encoded
        elsewhere: drca_common.setpoint_frames)."""
        m = self.mav
        seq: int = m.seq
        m.seq = (seq + 1) % 256
        return seq

    def velocity_message(self, target_system: int, vel_ned_m_s: np.ndarray
                         ) -> mav.MAVLink_message:
        """The setpoint drca_common.setpoint_frames encodes, as a pymavlink message."""
        return mav.MAVLink_set_position_target_local_ned_message(
            0, int(target_system), 1, mav.MAV_FRAME_LOCAL_NED, setpoint_frames.MASK_VELOCITY,
            0, 0, 0, *(float(x) for x in vel_ned_m_s), 0, 0, 0, 0, 0)

    def encode(self, messages: Iterable[mav.MAVLink_message]) -> bytes:
        """Packed (and, with a key, signed) frames, concatenated for one datagram."""
        return b"".join(self.encode_one(msg) for msg in messages)
