"""Parameter table of one vehicle: values, MAVLink types and the PARAM_VALUE wire encoding. Pure.

--ideal: every parameter REAL32 (today's mock). Realistic: the autopilot's own types
(flavour.Realism.params); integers travel bytewise in the float field on PX4 (the int32 bits
reinterpreted, MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE) and C-cast on ArduPilot.
"""

from __future__ import annotations

import math
import struct

from pymavlink.dialects.v20 import common as mav

REAL32 = mav.MAV_PARAM_TYPE_REAL32
INT_TYPES = frozenset((mav.MAV_PARAM_TYPE_UINT8, mav.MAV_PARAM_TYPE_INT8,
                       mav.MAV_PARAM_TYPE_UINT16, mav.MAV_PARAM_TYPE_INT16,
                       mav.MAV_PARAM_TYPE_UINT32, mav.MAV_PARAM_TYPE_INT32))


def int_to_bytewise(value: int) -> float:
    """The float whose bits are the int32 ``value`` (PX4's PARAM_VALUE encoding)."""
    return float(struct.unpack("<f", struct.pack("<i", value))[0])


def bytewise_to_int(value: float) -> int:
    """Inverse of :func:`int_to_bytewise`."""
    return int(struct.unpack("<i", struct.pack("<f", value))[0])


class ParamTable:
    """Named parameters (insertion order = index order), their types and read-only names."""

    def __init__(self, defaults: list[tuple[str, float, int]], bytewise: bool,
                 read_only: str) -> None:
        self.values = {name: float(value) for name, value, _ in defaults}
        self.types = {name: ptype for name, _, ptype in defaults}
        self.bytewise = bytewise
        self.read_only = read_only

    def message(self, name: str) -> mav.MAVLink_message:
        """PARAM_VALUE for ``name``."""
        names = list(self.values)
        ptype = self.types[name]
        value = self.values[name]
        wire = int_to_bytewise(round(value)) if self.bytewise and ptype in INT_TYPES else value
        return mav.MAVLink_param_value_message(name.encode("ascii"), wire, ptype, len(names),
                                               names.index(name))

    def set_from_wire(self, name: str, wire: float, wire_type: int) -> bool:
        """Apply a PARAM_SET; False when refused (read-only, NaN, or an int/float mismatch on a
        bytewise autopilot: PX4 then keeps the value and answers with it)."""
        if name == self.read_only:
            return False
        ptype = self.types[name]
        if ptype in INT_TYPES:
            if self.bytewise:
                if wire_type not in INT_TYPES:
                    return False
                self.values[name] = float(bytewise_to_int(wire))
                return True
            if not math.isfinite(wire):
                return False
            self.values[name] = float(round(wire))
            return True
        if not math.isfinite(wire) or (self.bytewise and wire_type in INT_TYPES):
            return False
        self.values[name] = float(wire)
        return True
