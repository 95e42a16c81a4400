"""The fast mission-protocol codec against pymavlink, both ways, over random field values."""

from __future__ import annotations

import struct
from typing import Any

import numpy as np
import pytest

from mission_export.link import wire
from mission_export.link.mav import mavlink

# pymavlink's classes of the messages the codec claims, and their field types (from pymavlink's
# own per-message type lists, not from the codec's tables).
CLASSES = [
    mavlink.MAVLink_mission_item_int_message,
    mavlink.MAVLink_mission_request_int_message,
    mavlink.MAVLink_mission_request_message,
    mavlink.MAVLink_mission_count_message,
    mavlink.MAVLink_mission_ack_message,
    mavlink.MAVLink_mission_clear_all_message,
]
_RANGES = {
    "uint8_t": (0, 255),
    "uint16_t": (0, 65535),
    "int32_t": (-(2**31), 2**31 - 1),
}
SEEDS = range(12)


def random_fields(cls: type, rng: np.random.Generator) -> dict[str, Any]:
    """Random values for every field of ``cls``; about a third of them zero (so that payloads
    get truncated at different places), floats exactly representable in float32."""
    out: dict[str, Any] = {}
    for name, kind in zip(cls.fieldnames, cls.fieldtypes, strict=True):
        if rng.random() < 0.35:
            out[name] = 0.0 if kind == "float" else 0
        elif kind == "float":
            out[name] = float(np.float32(rng.normal(0.0, 10.0 ** rng.integers(-3, 8))))
        else:
            lo, hi = _RANGES[kind]
            out[name] = int(rng.integers(lo, hi, endpoint=True))
    return out


def fields_of(msg: Any) -> dict[str, Any]:
    return {name: getattr(msg, name) for name in msg.get_fieldnames()}


def pymavlink_frame(msg: Any, seq: int, sysid: int, compid: int) -> bytes:
    mav = mavlink.MAVLink(None, sysid, compid)
    mav.seq = seq
    return bytes(msg.pack(mav))


def pymavlink_parse(data: bytes) -> list[Any]:
    return mavlink.MAVLink(None, 1, 1).parse_buffer(data) or []


@pytest.mark.parametrize("cls", CLASSES, ids=lambda c: c.msgname)
@pytest.mark.parametrize("seed", SEEDS)
def test_pymavlink_decodes_what_we_encode(cls: type, seed: int) -> None:
    """Every frame our encoder writes is byte-identical to pymavlink's and decodes (pymavlink)
    to the values we put in, header ids and sequence number included."""
    rng = np.random.default_rng(seed)
    for _ in range(20):
        values = random_fields(cls, rng)
        msg = cls(**values)
        seq, sysid, compid = (int(v) for v in rng.integers(0, 256, 3))
        frame = wire.encode(msg, seq, sysid, compid)
        assert frame == pymavlink_frame(msg, seq, sysid, compid)
        (back,) = pymavlink_parse(frame)
        assert back.get_type() == msg.get_type()
        assert fields_of(back) == values
        assert (back.get_seq(), back.get_srcSystem(), back.get_srcComponent()) == (
            seq,
            sysid,
            compid,
        )


@pytest.mark.parametrize("cls", CLASSES, ids=lambda c: c.msgname)
@pytest.mark.parametrize("seed", SEEDS)
def test_we_decode_what_pymavlink_encodes(cls: type, seed: int) -> None:
    """Every frame pymavlink writes decodes (ours) to a message equal to pymavlink's own
    decoding: type, fields, header, buffer and checksum."""
    rng = np.random.default_rng(100 + seed)
    for _ in range(20):
        values = random_fields(cls, rng)
        seq, sysid, compid = (int(v) for v in rng.integers(0, 256, 3))
        frame = pymavlink_frame(cls(**values), seq, sysid, compid)
        msgs, end = wire.decode_frames(frame)
        assert end == len(frame)
        (ours,) = msgs
        (ref,) = pymavlink_parse(frame)
        assert type(ours) is type(ref)
        assert fields_of(ours) == fields_of(ref) == values
        assert vars(ours.get_header()) == vars(ref.get_header())
        assert ours.get_msgbuf() == ref.get_msgbuf()
        assert ours.get_crc() == ref.get_crc()
        assert not ours.get_signed()


def test_all_zero_payload_travels_as_one_byte() -> None:
    """MAVLink 2 zero truncation: an all-zero payload is sent as one byte and decodes to zeros
    both ways."""
    msg = mavlink.MAVLink_mission_ack_message(0, 0, 0, 0)
    frame = wire.encode(msg, 9, 1, 1)
    assert frame is not None and frame[1] == 1 and len(frame) == 13
    (ours,), _ = wire.decode_frames(frame)
    (ref,) = pymavlink_parse(frame)
    assert fields_of(ours) == fields_of(ref) == fields_of(msg)


@pytest.mark.parametrize("seed", SEEDS)
def test_extension_field_and_longer_payloads(seed: int) -> None:
    """The mission_type extension decodes wherever the payload is cut; bytes past the fields we
    know (a newer dialect's extension, e.g. opaque_id) are ignored, as pymavlink ignores them."""
    rng = np.random.default_rng(200 + seed)
    for cls in (mavlink.MAVLink_mission_ack_message, mavlink.MAVLink_mission_count_message):
        values = random_fields(cls, rng)
        values["mission_type"] = int(rng.integers(1, 3))
        msg = cls(**values)
        fmt = wire.FORMATS[msg.get_msgId()]
        extra = struct.pack("<I", int(rng.integers(1, 2**32)))
        payload = fmt.packer.pack(*[getattr(msg, f) for f in fmt.wire_fields]) + extra
        head = struct.pack("<BBBBBBBHB", 0xFD, len(payload), 0, 0, 3, 7, 1, fmt.msgid, 0)
        body = head + payload
        crc = wire.mcrf4xx(body[1:] + bytes([cls.crc_extra]))
        frame = body + struct.pack("<H", crc)
        (ours,), end = wire.decode_frames(frame)
        (ref,) = pymavlink_parse(frame)
        assert end == len(frame)
        assert fields_of(ours) == fields_of(ref) == values


def _signed_frame() -> bytes:
    mav = mavlink.MAVLink(None, 1, 1)
    mav.signing.secret_key = bytes(range(32))
    mav.signing.sign_outgoing = True
    return bytes(mavlink.MAVLink_mission_request_int_message(255, 190, 4, 0).pack(mav))


def _v1_frame() -> bytes:
    mav = mavlink.MAVLink(None, 1, 1)
    return bytes(
        mavlink.MAVLink_mission_request_int_message(255, 190, 4, 0).pack(mav, force_mavlink1=True)
    )


def _bad_crc_frame() -> bytes:
    frame = bytearray(pymavlink_frame(mavlink.MAVLink_mission_count_message(255, 190, 5), 0, 1, 1))
    frame[-1] ^= 0x40
    return bytes(frame)


OTHERS = {
    "signed": _signed_frame,
    "mavlink1": _v1_frame,
    "heartbeat": lambda: pymavlink_frame(
        mavlink.MAVLink_heartbeat_message(2, 12, 0, 0, 4, 3), 0, 1, 1
    ),
    "bad checksum": _bad_crc_frame,
    "partial": lambda: pymavlink_frame(mavlink.MAVLink_mission_ack_message(1, 1, 0), 0, 1, 1)[:-3],
}


@pytest.mark.parametrize("kind", list(OTHERS))
def test_decoder_stops_at_what_it_leaves_to_pymavlink(kind: str) -> None:
    """Known frames before a signed, MAVLink 1, unknown, corrupted or partial frame are decoded;
    decoding stops at the first byte of that frame, for pymavlink to take from there."""
    first = pymavlink_frame(mavlink.MAVLink_mission_request_int_message(255, 190, 1, 0), 5, 1, 1)
    other = OTHERS[kind]()
    last = pymavlink_frame(mavlink.MAVLink_mission_ack_message(255, 190, 0, 0), 6, 1, 1)
    msgs, end = wire.decode_frames(first + other + last)
    assert end == len(first)
    assert [m.get_type() for m in msgs] == ["MISSION_REQUEST_INT"]


def test_unknown_message_is_not_encoded() -> None:
    """A message the codec does not know is left to pymavlink (encode returns None)."""
    hb = mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3)
    assert wire.encode(hb, 0, 255, 190) is None
    assert wire.pack(hb) is None and wire.message_key(hb, 1, 1) is None


@pytest.mark.parametrize("seed", SEEDS)
def test_frame_key_matches_message_key_and_checksum_catches_flips(seed: int) -> None:
    """The key of a frame a vehicle sends equals the key predicted from the message and its
    sender's ids, whatever the frame's sequence number; one flipped bit anywhere past the
    magic byte fails the checksum (or the key)."""
    rng = np.random.default_rng(300 + seed)
    cls = mavlink.MAVLink_mission_request_int_message
    values = random_fields(cls, rng)
    sysid, compid = (int(v) for v in rng.integers(1, 256, 2))
    msg = cls(**values)
    key = wire.message_key(msg, sysid, compid)
    fmt = wire.FORMATS[msg.get_msgId()]
    for seq in rng.integers(0, 256, 5):
        frame = pymavlink_frame(msg, int(seq), sysid, compid)
        assert wire.frame_key(frame) == key
        assert wire.intact(frame, fmt)
        bit = int(rng.integers(8, 8 * len(frame)))
        flipped = bytearray(frame)
        flipped[bit // 8] ^= 1 << (bit % 8)
        assert wire.frame_key(bytes(flipped)) != key or not wire.intact(bytes(flipped), fmt)
    assert wire.frame_key(frame + frame) is None  # not exactly one frame
