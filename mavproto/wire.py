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
import sys
from operator import attrgetter, itemgetter
from typing import Any

from mavproto.mavlink2 import mavutil

mavlink = mavutil.mavlink

try:
    from fastcrc.crc16 import mcrf4xx as _mcrf4xx  # what pymavlink uses when installed
except ImportError:  # pragma: no cover - pymavlink's pure-Python CRC is the fallback
    _mcrf4xx = None

__all__ = ["decode_datagram", "pack", "prepare"]

_MARKER = mavlink.PROTOCOL_MARKER_V2  # 0xFD
_SIGNED = mavlink.MAVLINK_IFLAG_SIGNED
_SIGNATURE_LEN = mavlink.MAVLINK_SIGNATURE_BLOCK_LEN  # 13
_HEADER = struct.Struct("<BBBBBBBHB")  # magic, len, incompat, compat, seq, sys, comp, id
_HEADER_LEN = 10
_PAYLOAD = "_mavplan_payload"  # where prepare() keeps a message's packed payload
_HEADER_AND_CRC = _HEADER_LEN + 2
_MIN_PACKET = _HEADER_AND_CRC


class _Layout:
    """What packing and unpacking one message class needs, looked up once."""

    __slots__ = ("cls", "crc_extra", "fields", "msg_id", "reorder", "size", "unpacker")

    def __init__(self, cls: type) -> None:
        self.cls = cls
        self.msg_id = cls.id
        self.crc_extra = bytes((cls.crc_extra,))
        self.unpacker = cls.unpacker
        self.size = cls.unpacker.size
        names = cls.ordered_fieldnames
        # attrgetter and itemgetter of one name or index return the value, not a 1-tuple
        if len(names) > 1:
            self.fields = attrgetter(*names)  # wire order
            self.reorder = itemgetter(*cls.orders)  # wire order -> constructor order
        else:
            self.fields = lambda m, n=names[0]: (getattr(m, n),)
            self.reorder = tuple


_layouts: dict[type, _Layout | None] = {}
# per dialect (its MAVLink class): message id -> _Layout, or None if pymavlink decodes it
_by_id: dict[type, dict[int, Any]] = {}


def _layout(cls: type) -> _Layout | None:
    """The layout of a message class, or None if pymavlink must handle it (arrays, strings)."""
    try:
        return _layouts[cls]
    except KeyError:
        pass
    dialect = sys.modules.get(cls.__module__)
    simple = (
        _mcrf4xx is not None
        and getattr(dialect, "WIRE_PROTOCOL_VERSION", "1.0") == "2.0"
        and bool(getattr(cls, "ordered_fieldnames", None))
        and not any(getattr(cls, "array_lengths", [1]))
        and "char" not in getattr(cls, "fieldtypes", ["char"])
    )
    layout = _layouts[cls] = _Layout(cls) if simple else None
    return layout


def prepare(msg: Any) -> None:
    """Pack ``msg``'s payload now, ahead of :func:`pack`; ``msg`` must not change afterwards."""
    layout = _layout(type(msg))
    if layout is not None and _PAYLOAD not in msg.__dict__:
        setattr(msg, _PAYLOAD, _payload(layout, msg))


def pack(mav: Any, msg: Any) -> bytes:
    """The packet ``mav.send(msg)`` would write, byte for byte (``mav.seq`` is not advanced)."""
    layout = _layout(type(msg))
    if layout is None or mav.signing.sign_outgoing:
        return msg.pack(mav)
    payload = msg.__dict__.get(_PAYLOAD) or _payload(layout, msg)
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


def _payload(layout: _Layout, msg: Any) -> bytes:
    payload = layout.unpacker.pack(*layout.fields(msg))
    # MAVLink 2 drops trailing zero bytes of the payload (at least one byte stays)
    return payload.rstrip(b"\0") or payload[:1]


def decode_datagram(mav: Any, data: bytes) -> list[Any]:
    """The messages in one received datagram; invalid or rejected packets are left out.

    One unsigned MAVLink 2 packet of a known, array-free message (the mission
    protocol's traffic) is decoded here; anything else goes through
    ``mav.decode`` or, for several packets or MAVLink 1, ``mav.parse_buffer``,
    which check signatures as the connection is set up to.
    """
    n = len(data)
    if n < _MIN_PACKET or data[0] != _MARKER:
        return _parse(mav, data)
    mlen = data[1]
    if data[2] or mlen + _HEADER_AND_CRC != n or mav.signing.secret_key is not None:
        return _decode_other(mav, data)
    msg_id = data[7] | data[8] << 8 | data[9] << 16
    try:
        layout = _by_id[type(mav)][msg_id]
    except KeyError:
        layout = _lookup(mav, msg_id)
    if layout is None:
        return _decode(mav, data)
    end = _HEADER_LEN + mlen
    crc = _mcrf4xx(layout.crc_extra, _mcrf4xx(data[1:end], 0xFFFF))
    if crc != data[end] | data[end + 1] << 8:
        return []  # corrupt: pymavlink would raise "invalid MAVLink CRC"
    payload = data[_HEADER_LEN:end]
    pad = layout.size - mlen
    values = layout.unpacker.unpack(payload + bytes(pad) if pad > 0 else payload[: layout.size])
    try:
        msg = layout.cls(*layout.reorder(values))
    except Exception:
        return []
    msg._msgbuf = bytearray(data)
    msg._payload = payload
    msg._crc = crc
    header = msg._header  # the constructor's MAVLink_header(msg_id): fill in the rest
    header.mlen, header.seq, header.srcSystem, header.srcComponent = mlen, data[4], data[5], data[6]
    header.compat_flags = data[3]
    mav.total_packets_received += 1
    mav.total_bytes_received += n
    return [msg]


def _lookup(mav: Any, msg_id: int) -> _Layout | None:
    """The layout of a message id in the dialect ``mav`` belongs to (remembered)."""
    dialect = sys.modules[type(mav).__module__]
    cls = dialect.mavlink_map.get(msg_id)
    layout = None if cls is None else _layout(cls)
    _by_id.setdefault(type(mav), {})[msg_id] = layout
    return layout


def _decode_other(mav: Any, data: bytes) -> list[Any]:
    """A signed packet, several packets, a torn one, or flags this version does not know."""
    incompat = data[2]
    if incompat & ~_SIGNED:
        return []  # pymavlink's parser rejects unknown incompat flags too
    whole = data[1] + _HEADER_AND_CRC + (_SIGNATURE_LEN if incompat & _SIGNED else 0)
    if whole != len(data):
        return _parse(mav, data)
    return _decode(mav, data)


def _decode(mav: Any, data: bytes) -> list[Any]:
    """One whole packet through pymavlink (signature checks, unknown ids, arrays)."""
    try:
        msg = mav.decode(bytearray(data))
    except Exception:  # MAVError of whichever dialect: a bad CRC or signature
        return []  # dropped, as the stream parser would
    mav.total_packets_received += 1
    mav.total_bytes_received += len(data)
    return [msg]


def _parse(mav: Any, data: bytes) -> list[Any]:
    """Anything else (MAVLink 1, several packets) through pymavlink's stream parser."""
    try:
        msgs = mav.parse_buffer(data) or []
    except Exception:  # MAVError of whichever dialect
        return []
    return [m for m in msgs if m.get_type() != "BAD_DATA"]
