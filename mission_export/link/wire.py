"""A fast MAVLink 2 codec for the messages of the mission protocol, beside pymavlink's.

A mission transfer is hundreds of tiny messages, one round trip each, and pymavlink spends most
of each round trip in Python: its byte-at-a-time frame parser, and a generic packer. This module
encodes and decodes the six messages a transfer is made of (MISSION_COUNT, MISSION_REQUEST,
MISSION_REQUEST_INT, MISSION_ITEM_INT, MISSION_ACK, MISSION_CLEAR_ALL) with one ``struct`` call
and one CRC each, straight from and into pymavlink's own message classes, so that the code
above cannot tell which codec ran.

It only ever handles **unsigned** MAVLink 2 frames (incompat_flags 0): a signed frame, a
MAVLink 1 frame, an unknown message, a bad checksum or anything unexpected is left to pymavlink
(which checks signatures, counts errors and knows the whole dialect). The caller decides when
to use it: :class:`mission_export.link.connection.MavConnection` does so only while signing is
off in both directions.

Wire format (mavlink.io, "Serialization"): ``0xFD len incompat compat seq sysid compid msgid[3]
payload crc[2]``; the payload holds the fields sorted by type size (largest first), then the
extension fields in definition order, with trailing zero bytes cut off (at least one byte
stays); a receiver pads a short payload with zeros and ignores bytes past the fields it knows.
The checksum is CRC-16/MCRF4XX over everything after the magic byte, followed by the message's
CRC_EXTRA byte (a hash of its base fields' names and types).
"""

from __future__ import annotations

import struct
from operator import attrgetter, itemgetter
from typing import Any

from fastcrc.crc16 import mcrf4xx

from .mav import mavlink

__all__ = [
    "FORMATS",
    "MAGIC_V2",
    "WireFormat",
    "decode_frames",
    "encode",
    "encode_frame",
    "frame_key",
    "intact",
    "item_payload",
    "message_key",
    "pack",
]

#: First byte of a MAVLink 2 frame.
MAGIC_V2 = 0xFD
_HEADER = struct.Struct("<BBBBBBBHB")  # magic, len, incompat, compat, seq, sys, comp, msgid
_HEADER_LEN = 10
_CRC_LEN = 2


class WireFormat:
    """How one message is laid out on the wire.

    Parameters
    ----------
    msgid : int
        MAVLink message id.
    crc_extra : int
        The message's CRC_EXTRA byte.
    wire_fields : tuple of str
        Field names in payload order (size-sorted base fields, then extensions).
    struct_format : str
        ``struct`` format of the whole payload (extensions included), little-endian.
    cls : type
        pymavlink's class of the message (the container both codecs fill).

    Attributes
    ----------
    size : int
        Payload length with every field, bytes.
    """

    __slots__ = (
        "cls",
        "crc_extra",
        "extra",
        "get",
        "msgid",
        "packer",
        "pads",
        "size",
        "to_ctor",
        "wire_fields",
    )

    def __init__(
        self,
        msgid: int,
        crc_extra: int,
        wire_fields: tuple[str, ...],
        struct_format: str,
        cls: type,
    ) -> None:
        ctor: list[str] = list(cls.fieldnames)  # type: ignore[attr-defined]
        if sorted(ctor) != sorted(wire_fields):
            raise ValueError(f"msgid {msgid}: fields {wire_fields} are not {ctor}")
        self.msgid = msgid
        self.crc_extra = crc_extra
        self.wire_fields = wire_fields
        self.cls = cls
        self.packer = struct.Struct(struct_format)
        self.size = self.packer.size
        self.extra = bytes([crc_extra])
        #: The field values of a message, in payload order.
        self.get = attrgetter(*wire_fields)
        #: Unpacked payload values reordered for the class's constructor (definition order).
        self.to_ctor = itemgetter(*[wire_fields.index(name) for name in ctor])
        #: Zero bytes that restore the cut-off tail of an ``n``-byte payload, by ``n``.
        self.pads = tuple(bytes(self.size - n) for n in range(self.size + 1))


def _fmt(msgid: int, extra: int, layout: str, cls: type) -> WireFormat:
    fields = tuple(name for name, _ in (f.split(":") for f in layout.split()))
    codes = "".join(code for _, code in (f.split(":") for f in layout.split()))
    return WireFormat(msgid, extra, fields, "<" + codes, cls)


#: The mission-protocol messages this codec knows, by message id (common.xml; f float32,
#: i int32, H uint16, B uint8; mission_type is an extension field of each).
FORMATS: dict[int, WireFormat] = {
    f.msgid: f
    for f in (
        _fmt(
            73,
            38,
            "param1:f param2:f param3:f param4:f x:i y:i z:f seq:H command:H target_system:B "
            "target_component:B frame:B current:B autocontinue:B mission_type:B",
            mavlink.MAVLink_mission_item_int_message,
        ),
        _fmt(
            51,
            196,
            "seq:H target_system:B target_component:B mission_type:B",
            mavlink.MAVLink_mission_request_int_message,
        ),
        _fmt(
            40,
            230,
            "seq:H target_system:B target_component:B mission_type:B",
            mavlink.MAVLink_mission_request_message,
        ),
        _fmt(
            44,
            221,
            "count:H target_system:B target_component:B mission_type:B",
            mavlink.MAVLink_mission_count_message,
        ),
        _fmt(
            47,
            153,
            "target_system:B target_component:B type:B mission_type:B",
            mavlink.MAVLink_mission_ack_message,
        ),
        _fmt(
            45,
            232,
            "target_system:B target_component:B mission_type:B",
            mavlink.MAVLink_mission_clear_all_message,
        ),
    )
}

_BY_CLASS: dict[type, WireFormat] = {f.cls: f for f in FORMATS.values()}


def encode_frame(
    fmt: WireFormat, payload: bytes, seq: int, src_system: int, src_component: int
) -> bytes:
    """One unsigned MAVLink 2 frame around an (untruncated or truncated) ``payload``.

    Trailing zero bytes of the payload are cut off here (at least one byte stays).
    """
    body = payload.rstrip(b"\0") or b"\0"
    head = _HEADER.pack(
        MAGIC_V2,
        len(body),
        0,
        0,
        seq,
        src_system,
        src_component,
        fmt.msgid & 0xFFFF,
        fmt.msgid >> 16,
    )
    frame = head + body
    crc = mcrf4xx(frame[1:] + fmt.extra)
    return frame + crc.to_bytes(2, "little")


_ITEM_PACK = FORMATS[73].packer.pack


def item_payload(item: Any, target_system: int, target_component: int) -> bytes:
    """The (untruncated) MISSION_ITEM_INT payload of a mission item addressed to a vehicle,
    packed straight from the item's fields (what :func:`pack` gives for
    ``upload.item_message(item, target_system, target_component)``, without the message)."""
    return _ITEM_PACK(
        item.param1,
        item.param2,
        item.param3,
        item.param4,
        item.x,
        item.y,
        item.z,
        item.seq,
        item.command,
        target_system,
        target_component,
        item.frame,
        item.current,
        item.autocontinue,
        item.mission_type,
    )


def pack(msg: Any) -> tuple[WireFormat, bytes] | None:
    """The wire format and (untruncated) payload of a pymavlink message, or None when this
    codec does not know its type."""
    fmt = _BY_CLASS.get(type(msg))
    if fmt is None:
        return None
    return fmt, fmt.packer.pack(*fmt.get(msg))


def message_key(msg: Any, src_system: int, src_component: int) -> bytes | None:
    """What identifies the frame a peer with ids ``src_system``/``src_component`` sends for
    ``msg``: the frame's bytes from the sender's ids to the end of the payload (everything
    but the magic, length, flags, the sender's own sequence number and the checksum), or None
    for a message this codec does not know. Compare with :func:`frame_key`."""
    packed = pack(msg)
    if packed is None:
        return None
    fmt, payload = packed
    msgid = fmt.msgid
    head = bytes((src_system, src_component, msgid & 0xFF, msgid >> 8 & 0xFF, msgid >> 16))
    return head + (payload.rstrip(b"\0") or b"\0")


def frame_key(data: bytes) -> bytes | None:
    """The :func:`message_key` of a datagram that is exactly one unsigned MAVLink 2 frame,
    else None (its checksum is not checked: see :func:`intact`)."""
    if len(data) < _HEADER_LEN + _CRC_LEN or data[0] != MAGIC_V2 or data[2]:
        return None
    if len(data) != _HEADER_LEN + _CRC_LEN + data[1]:
        return None
    return data[5:-2]


def intact(data: bytes, fmt: WireFormat) -> bool:
    """Whether the checksum of the single frame ``data`` (a message of ``fmt``) is right."""
    return mcrf4xx(data[1:-2] + fmt.extra) == data[-2] | data[-1] << 8


def encode(msg: Any, seq: int, src_system: int, src_component: int) -> bytes | None:
    """The unsigned MAVLink 2 frame of a pymavlink message, or None when this codec does not
    know its type (then pymavlink packs it).

    Parameters
    ----------
    msg : pymavlink message
        Its field values are read as they are (no range check beyond what ``struct`` does).
    seq : int
        Frame sequence number, 0..255.
    src_system, src_component : int
        Our MAVLink ids.
    """
    fmt = _BY_CLASS.get(type(msg))
    if fmt is None:
        return None
    payload = fmt.packer.pack(*fmt.get(msg))
    return encode_frame(fmt, payload, seq, src_system, src_component)


def _decode_one(data: bytes | bytearray, pos: int) -> tuple[Any, int] | None:
    """The message of the unsigned, known, intact MAVLink 2 frame at ``data[pos:]`` and the
    position after it; None for anything else."""
    if len(data) - pos < _HEADER_LEN + _CRC_LEN:
        return None
    magic, n, incompat, compat, seq, sysid, compid, low, high = _HEADER.unpack_from(data, pos)
    msgid = low | high << 16
    fmt = FORMATS.get(msgid)
    end = pos + _HEADER_LEN + n + _CRC_LEN
    if magic != MAGIC_V2 or incompat or fmt is None or len(data) < end:
        return None
    crc = data[end - 2] | data[end - 1] << 8
    if mcrf4xx(data[pos + 1 : end - 2] + fmt.extra) != crc:
        return None
    payload = data[pos + _HEADER_LEN : end - 2]
    size = fmt.size
    # A receiver pads a zero-truncated payload and ignores fields it does not know.
    full = payload + fmt.pads[n] if n < size else payload[:size]
    msg = fmt.cls(*fmt.to_ctor(fmt.packer.unpack(full)))
    msg._header = mavlink.MAVLink_header(msgid, 0, compat, n, seq, sysid, compid)
    msg._msgbuf = bytearray(data[pos:end])
    msg._payload = bytes(payload)
    msg._crc = crc
    return msg, end


def decode_frames(data: bytes | bytearray) -> tuple[list[Any], int]:
    """The messages at the start of a received datagram (or stream chunk) that this codec knows.

    Returns
    -------
    messages : list
        pymavlink message objects, in order, for the frames decoded here.
    end : int
        Where decoding stopped: ``len(data)``, or the first byte of a frame this codec leaves to
        pymavlink (signed, MAVLink 1, another message, a checksum error, a partial frame). The
        caller hands ``data[end:]`` to pymavlink's parser, and only calls this when that parser
        holds no partial frame of its own (else bytes would be read out of order).
    """
    out: list[Any] = []
    pos = 0
    size = len(data)
    while pos < size:
        got = _decode_one(data, pos)
        if got is None:
            break
        out.append(got[0])
        pos = got[1]
    return out, pos
