"""PARAM_VALUE's float, and the integer parameter it carries (C cast or bytewise).

PARAM_VALUE and PARAM_SET carry every value in a float. ArduPilot converts an integer
parameter to it (a C cast, MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST); PX4 copies its
bytes (MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE: MIS_TKO_LAND_REQ 2, an INT32,
arrives as the float whose bits are 2, about 2.8e-45; PX4 SITL sends it so).
"""

from __future__ import annotations

import struct

from pymavlink.dialects.v20 import common as mavlink

_INT_TYPES = {
    mavlink.MAV_PARAM_TYPE_UINT8: "<B",
    mavlink.MAV_PARAM_TYPE_INT8: "<b",
    mavlink.MAV_PARAM_TYPE_UINT16: "<H",
    mavlink.MAV_PARAM_TYPE_INT16: "<h",
    mavlink.MAV_PARAM_TYPE_UINT32: "<I",
    mavlink.MAV_PARAM_TYPE_INT32: "<i",
}


def decode_value(value: float, param_type: int, bytewise: bool) -> float:
    """The parameter's value from PARAM_VALUE's ``param_value``: as it is (C-cast
    encoding, or a REAL32), or for ``bytewise`` integer types the integer in its bytes."""
    fmt = _INT_TYPES.get(int(param_type))
    if not bytewise or fmt is None:
        return float(value)
    raw = struct.pack("<f", value)
    return float(struct.unpack(fmt, raw[: struct.calcsize(fmt)])[0])


def encode_value(value: float, param_type: int, bytewise: bool) -> float:
    """The ``param_value`` that carries ``value`` (the inverse of :func:`decode_value`)."""
    fmt = _INT_TYPES.get(int(param_type))
    if not bytewise or fmt is None:
        return float(value)
    raw = struct.pack(fmt, int(value)).ljust(4, b"\0")
    return struct.unpack("<f", raw)[0]
