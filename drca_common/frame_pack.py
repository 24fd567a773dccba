"""Unsigned MAVLink 2 frames packed from pymavlink messages in one step, byte for byte as
pymavlink's ``MAVLink_message.pack`` writes them, at a fraction of its cost.

pymavlink packs the payload with one ``struct`` call, then builds a header object, strips the
payload's trailing zeros in a Python loop and wraps the checksum in an object: about 10 µs a
frame, most of what sitl-mock spends sending 100 vehicles' telemetry. Here a message class's
fields are read by one ``operator.attrgetter`` (prepared once per class, from the metadata
pymavlink generates: wire order, array lengths, char fields), and the header and the checksum
(CRC-16/MCRF4XX with the message's CRC_EXTRA, by fastcrc, which pymavlink itself uses when it
is installed) are one ``struct`` call and two C calls.

Signed frames keep going through pymavlink (drca_common.mavlink_codec.Codec.encode_one).
"""

from __future__ import annotations

import operator
import struct
from collections.abc import Callable
from typing import Any

from fastcrc import crc16
from pymavlink.dialects.v20 import common as mav

_HEADER = struct.Struct("<BBBBBBBHB")
_CRC = struct.Struct("<H")
_mcrf4xx = crc16.mcrf4xx


class _Packer:
    """How to read one message class's payload values, in wire order."""

    __slots__ = ("crc_extra", "msg_id", "payload", "values")

    def __init__(self, cls: type[mav.MAVLink_message]) -> None:
        names, spread = [], []
        kinds = dict(zip(cls.fieldnames, cls.fieldtypes, strict=True))   # declared order
        for name, length in zip(cls.ordered_fieldnames, cls.array_lengths, strict=True):
            kind = kinds[name]                                         # wire order
            if kind == "char":                       # str or bytes, packed from its raw bytes
                names.append(f"_{name}_raw")
            else:
                names.append(name)
            spread.append(length if kind != "char" and length > 0 else 0)
        get = operator.attrgetter(*names)
        single = len(names) == 1
        self.values: Callable[[Any], tuple[Any, ...]]
        if any(spread):
            def values(msg: Any) -> tuple[Any, ...]:
                got = (get(msg),) if single else get(msg)
                out: list[Any] = []
                for value, length in zip(got, spread, strict=True):
                    if length:
                        out.extend(value[:length])
                    else:
                        out.append(value)
                return tuple(out)
            self.values = values
        elif single:
            self.values = lambda msg: (get(msg),)
        else:
            self.values = get
        self.payload = cls.unpacker
        self.crc_extra = bytes((cls.crc_extra,))
        self.msg_id = cls.id


_PACKERS: dict[type, _Packer] = {}


def pack_unsigned(msg: mav.MAVLink_message, seq: int, src_system: int,
                  src_component: int) -> bytes:
    """One unsigned MAVLink 2 frame of ``msg`` (the bytes pymavlink would pack)."""
    cls = type(msg)
    packer = _PACKERS.get(cls)
    if packer is None:
        packer = _PACKERS[cls] = _Packer(cls)
    payload = packer.payload.pack(*packer.values(msg)).rstrip(b"\x00") \
        or b"\x00"                               # MAVLink 2 truncation keeps one byte
    msg_id = packer.msg_id
    header = _HEADER.pack(mav.PROTOCOL_MARKER_V2, len(payload), 0, 0, seq, src_system,
                          src_component, msg_id & 0xFFFF, msg_id >> 16)
    crc = _mcrf4xx(packer.crc_extra, _mcrf4xx(header[1:] + payload, 0xFFFF))
    return header + payload + _CRC.pack(crc)
