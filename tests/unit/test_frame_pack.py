"""drca_common.frame_pack packs every message of the common dialect as pymavlink does."""

from __future__ import annotations

import random

import pytest
from pymavlink.dialects.v20 import common as mav

from drca_common.frame_pack import pack_unsigned

_INT_BITS = {"int8_t": (8, True), "uint8_t": (8, False), "int16_t": (16, True),
             "uint16_t": (16, False), "int32_t": (32, True), "uint32_t": (32, False),
             "int64_t": (64, True), "uint64_t": (64, False)}


def _value(kind: str, length: int, rng: random.Random, zero: bool) -> object:
    """A random value of a field; with ``zero``, mostly zeros (the payload's tail truncates)."""
    def one() -> object:
        if zero and rng.random() < 0.8:
            return 0.0 if kind in ("float", "double") else 0
        if kind in ("float", "double"):
            return rng.uniform(-1e6, 1e6)
        bits, signed = _INT_BITS[kind]
        low = -(1 << (bits - 1)) if signed else 0
        return rng.randint(low, low + (1 << bits) - 1)
    if kind == "char":
        text = "" if zero else "".join(rng.choice("abcXYZ09_") for _ in range(
            rng.randint(0, length)))
        return text.encode()
    return [one() for _ in range(length)] if length else one()


def _message(cls: type, rng: random.Random, zero: bool) -> mav.MAVLink_message:
    kinds = dict(zip(cls.fieldnames, cls.fieldtypes, strict=True))      # declared order
    values = {name: _value(kinds[name], length, rng, zero) for name, length in    # wire order
              zip(cls.ordered_fieldnames, cls.array_lengths, strict=True)}
    return cls(*(values[name] for name in cls.fieldnames))


@pytest.mark.parametrize("zero", [False, True], ids=["random", "mostly-zero"])
def test_every_common_message_packs_to_pymavlinks_bytes(zero):
    """Random field values (and all-zero tails, which MAVLink 2 truncates) for every message
    of the dialect, several sequence numbers and senders: the frames are identical."""
    rng = random.Random(20100601)
    sender = mav.MAVLink(None, srcSystem=1, srcComponent=1)
    checked = 0
    for cls in mav.mavlink_map.values():
        for _ in range(4):
            msg = _message(cls, rng, zero)
            sender.seq, sender.srcSystem = rng.randrange(256), rng.randint(1, 255)
            sender.srcComponent = rng.randint(0, 255)
            expected = msg.pack(sender)
            assert pack_unsigned(msg, sender.seq, sender.srcSystem,
                                 sender.srcComponent) == expected, cls.msgname
            checked += 1
    assert checked == 4 * len(mav.mavlink_map) > 800
