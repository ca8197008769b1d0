"""Parameter values on the wire: the autopilots' two encodings of integers in a float field.

Parameters travel as a float field (``PARAM_VALUE.param_value``, ``PARAM_SET.param_value``) with
a ``param_type``. How an integer fills that field is the autopilot's choice, announced in
``AUTOPILOT_VERSION.capabilities``: ArduPilot casts it (``MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_
C_CAST``: 2 is 2.0), PX4 copies its bytes (``..._PARAM_ENCODE_BYTEWISE``: the int32 2 is the float
whose bytes are ``02 00 00 00``, 2.8e-45). :func:`param_encoding`, :func:`decode_param` and
:func:`encode_param` do both; the four bytes are read from and written to the wire as they are, so
no integer is changed by a float conversion on the way (a byte pattern that is a signalling NaN
would be).
"""

from __future__ import annotations

import math
import struct
from typing import Any

from mfrl.mavlink.autopilots import BYTEWISE, C_CAST, Autopilot
from mfrl.mavlink.protocol import mavlink

__all__ = [
    "BYTEWISE",
    "C_CAST",
    "INT_PARAM_FORMATS",
    "decode_param",
    "encode_param",
    "param_encoding",
    "param_id",
    "param_message",
    "value_bytes",
]

#: Integer ``MAV_PARAM_TYPE`` -> its little-endian struct format (the first bytes of the field).
INT_PARAM_FORMATS: dict[int, str] = {
    mavlink.MAV_PARAM_TYPE_UINT8: "<B",
    mavlink.MAV_PARAM_TYPE_INT8: "<b",
    mavlink.MAV_PARAM_TYPE_UINT16: "<H",
    mavlink.MAV_PARAM_TYPE_INT16: "<h",
    mavlink.MAV_PARAM_TYPE_UINT32: "<I",
    mavlink.MAV_PARAM_TYPE_INT32: "<i",
}


def param_encoding(autopilot: Autopilot | None, capabilities: int | None = None) -> str:
    """:data:`BYTEWISE` or :data:`C_CAST`: what ``AUTOPILOT_VERSION.capabilities`` announces, or
    without it the family's own (PX4 bytewise, ArduPilot and others C-cast)."""
    if capabilities is not None:
        if capabilities & mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE:
            return BYTEWISE
        if capabilities & mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST:
            return C_CAST
    return autopilot.param_encoding if autopilot is not None else C_CAST


def value_bytes(m: Any) -> bytes:
    """The four bytes of a ``PARAM_VALUE`` or ``PARAM_SET``'s ``param_value`` as received (the
    first field of both payloads; MAVLink 2 drops trailing zero bytes)."""
    buf = bytes(m.get_msgbuf())
    if not buf:  # built here, never packed
        return struct.pack("<f", m.param_value)
    header = 10 if buf[0] == mavlink.PROTOCOL_MARKER_V2 else 6
    raw = buf[header : header + min(buf[1], 4)]
    return raw + bytes(4 - len(raw))


def decode_param(raw: bytes, param_type: int, encoding: str) -> float:
    """A parameter's value from the four bytes of its float field: an ``int`` for the integer
    types (INT8 ... UINT32), a float for REAL32 (and for the 64-bit types, which the float
    field cannot hold)."""
    value = struct.unpack("<f", raw)[0]
    fmt = INT_PARAM_FORMATS.get(param_type)
    if fmt is None:
        return value
    if encoding == BYTEWISE:
        return struct.unpack(fmt, raw[: struct.calcsize(fmt)])[0]
    return int(value) if math.isfinite(value) and value == int(value) else value


def encode_param(value: float, param_type: int, encoding: str) -> bytes:
    """The four bytes of the float field for ``value`` of ``param_type``; ``ValueError`` for a
    value that is not finite, and for an integer type given a fraction or a value out of its
    range."""
    if not math.isfinite(value):
        raise ValueError(f"{value!r} is not a finite number")
    fmt = INT_PARAM_FORMATS.get(param_type)
    if fmt is None:
        return struct.pack("<f", float(value))
    if value != int(value):
        raise ValueError(f"{value!r} is not an integer")
    try:
        packed = struct.pack(fmt, int(value))
    except struct.error:
        name = mavlink.enums["MAV_PARAM_TYPE"][param_type].name.removeprefix("MAV_PARAM_TYPE_")
        raise ValueError(f"{int(value)} is out of the range of {name}") from None
    if encoding == BYTEWISE:
        return packed + bytes(4 - len(packed))
    return struct.pack("<f", float(int(value)))


def param_message(msg: Any, raw: bytes) -> Any:
    """``msg`` (a ``PARAM_VALUE`` or ``PARAM_SET`` built by pymavlink) sending ``raw`` as its
    ``param_value`` bytes exactly (pymavlink would pack a float, which can change them)."""
    pack = msg._pack  # the payload packer every message's pack() ends in

    def exact(mav: Any, crc_extra: int, payload: bytes, force_mavlink1: bool = False) -> bytes:
        return pack(mav, crc_extra, raw + payload[4:], force_mavlink1=force_mavlink1)

    msg._pack = exact
    msg.param_value = struct.unpack("<f", raw)[0]
    return msg


def param_id(m: Any) -> str:
    """A ``PARAM_*`` message's ``param_id`` as text (pymavlink gives str or bytes)."""
    pid = m.param_id if isinstance(m.param_id, str) else m.param_id.decode(errors="replace")
    return pid.rstrip("\x00")
