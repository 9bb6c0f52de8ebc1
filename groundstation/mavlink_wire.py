"""MAVLink 2 packets to and from pymavlink message objects, without pymavlink's slow paths.

pymavlink's own ``msg.pack(mav)`` and ``mav.parse_char`` build several
temporary objects and run a byte-stream parser for every message; on a UDP
link, where every datagram is one whole packet, that is most of a ground
station's time per mission item. :func:`pack` and :func:`decode_datagram`
do the same work directly (one struct call for the header, one for the
payload, a C CRC) and produce byte-identical packets and equal message
objects. Whatever they do not handle themselves they hand to pymavlink:
signed packets and signing connections, messages with array or string
fields, unknown message ids, several packets in one datagram, anything
malformed.

Both take the connection's ``MAVLink`` object (``conn.mav``) for its
sequence number, system and component ids and signing state; :func:`pack`
does not advance the sequence number (the caller does, once the packet is
written, as ``MAVLink.send`` does).
"""

from __future__ import annotations

import struct
from operator import attrgetter
from typing import Any

from groundstation.mavlink2 import mavutil

mavlink = mavutil.mavlink

try:
    from fastcrc.crc16 import mcrf4xx as _mcrf4xx  # what pymavlink uses when installed
except ImportError:  # pragma: no cover - pymavlink's pure-Python CRC is the fallback
    _mcrf4xx = None

__all__ = ["decode_datagram", "pack"]

_MARKER = mavlink.PROTOCOL_MARKER_V2  # 0xFD
_SIGNED = mavlink.MAVLINK_IFLAG_SIGNED
_SIGNATURE_LEN = mavlink.MAVLINK_SIGNATURE_BLOCK_LEN  # 13
_HEADER = struct.Struct("<BBBBBBBHB")  # magic, len, incompat, compat, seq, sys, comp, id
_HEADER_LEN = 10
_ENABLED = _mcrf4xx is not None and float(mavlink.WIRE_PROTOCOL_VERSION) >= 2.0


class _Layout:
    """What packing and unpacking one message class needs, looked up once."""

    __slots__ = ("crc_extra", "fields", "msg_id", "orders", "size", "unpacker")

    def __init__(self, cls: type) -> None:
        self.msg_id = cls.id
        self.crc_extra = bytes((cls.crc_extra,))
        self.unpacker = cls.unpacker
        self.size = cls.unpacker.size
        self.orders = tuple(cls.orders)
        names = cls.ordered_fieldnames
        # attrgetter of one name returns the value, not a 1-tuple
        self.fields = attrgetter(*names) if len(names) > 1 else (lambda m, n=names[0]: (getattr(m, n),))


_layouts: dict[type, _Layout | None] = {}


def _layout(cls: type) -> _Layout | None:
    """The layout of a message class, or None if pymavlink must handle it (arrays, strings)."""
    try:
        return _layouts[cls]
    except KeyError:
        pass
    simple = (
        _ENABLED
        and bool(getattr(cls, "ordered_fieldnames", None))
        and not any(getattr(cls, "array_lengths", [1]))
        and "char" not in getattr(cls, "fieldtypes", ["char"])
    )
    layout = _layouts[cls] = _Layout(cls) if simple else None
    return layout


def pack(mav: Any, msg: Any) -> bytes:
    """The packet ``mav.send(msg)`` would write, byte for byte (``mav.seq`` is not advanced)."""
    layout = _layout(type(msg))
    if layout is None or mav.signing.sign_outgoing:
        return msg.pack(mav)
    payload = layout.unpacker.pack(*layout.fields(msg))
    # MAVLink 2 drops trailing zero bytes of the payload (at least one byte stays)
    payload = payload.rstrip(b"\0") or payload[:1]
    msg_id = layout.msg_id
    head = _HEADER.pack(
        _MARKER,
        len(payload),
        0,
        0,
        mav.seq,
        mav.srcSystem,
        mav.srcComponent,
        msg_id & 0xFFFF,
        msg_id >> 16,
    )
    body = head + payload
    crc = _mcrf4xx(layout.crc_extra, _mcrf4xx(body[1:], 0xFFFF))
    return body + crc.to_bytes(2, "little")


def decode_datagram(mav: Any, data: bytes) -> list[Any]:
    """The messages in one received datagram; invalid or rejected packets are left out.

    One unsigned MAVLink 2 packet of a known, array-free message (the mission
    protocol's traffic) is decoded here; anything else goes through
    ``mav.decode`` or, for several packets or MAVLink 1, ``mav.parse_buffer``,
    which check signatures as the connection is set up to.
    """
    n = len(data)
    if n < _HEADER_LEN + 2 or data[0] != _MARKER or data[1] + _HEADER_LEN + 2 > n:
        return _parse(mav, data)
    incompat = data[2]
    if incompat & ~_SIGNED:
        return []  # flags this version does not know: pymavlink's parser rejects them too
    whole = data[1] + _HEADER_LEN + 2 + (_SIGNATURE_LEN if incompat & _SIGNED else 0)
    if whole != n:
        return _parse(mav, data)  # several packets, or a torn one
    if incompat or mav.signing.secret_key is not None:
        return _decode(mav, data)
    _, mlen, _, compat, seq, src_system, src_component, id_low, id_high = _HEADER.unpack_from(data)
    msg_id = id_low | id_high << 16
    cls = mavlink.mavlink_map.get(msg_id)
    layout = None if cls is None else _layout(cls)
    if layout is None:
        return _decode(mav, data)
    end = _HEADER_LEN + mlen
    crc = _mcrf4xx(layout.crc_extra, _mcrf4xx(data[1:end], 0xFFFF))
    if crc != data[end] | data[end + 1] << 8:
        return []  # corrupt: pymavlink would raise "invalid MAVLink CRC"
    payload = data[_HEADER_LEN:end]
    size = layout.size
    values = layout.unpacker.unpack(
        payload + bytes(size - mlen) if mlen < size else payload[:size]
    )
    try:
        msg = cls(*[values[i] for i in layout.orders])
    except Exception:
        return []
    msg._msgbuf = bytearray(data)
    msg._payload = payload
    msg._crc = crc
    msg._header = mavlink.MAVLink_header(
        msg_id, 0, compat, mlen, seq, src_system, src_component
    )
    mav.total_packets_received += 1
    mav.total_bytes_received += n
    return [msg]


def _decode(mav: Any, data: bytes) -> list[Any]:
    """One whole packet through pymavlink (signature checks, unknown ids, arrays)."""
    try:
        msg = mav.decode(bytearray(data))
    except mavlink.MAVError:
        return []  # a bad CRC or signature: dropped, as the stream parser would
    mav.total_packets_received += 1
    mav.total_bytes_received += len(data)
    return [msg]


def _parse(mav: Any, data: bytes) -> list[Any]:
    """Anything else (MAVLink 1, several packets) through pymavlink's stream parser."""
    try:
        msgs = mav.parse_buffer(data) or []
    except mavlink.MAVError:
        return []
    return [m for m in msgs if m.get_type() != "BAD_DATA"]
