"""Answers prepared ahead of an upload machine: what is taken, when, and that it is the
machine's own answer."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from mission_export.items import MavCmd, MissionItem
from mission_export.link.answers import BATCH, AnswerAhead
from mission_export.link.mav import mavlink
from mission_export.link.upload import UploadMachine

OWN = (255, 190)
VEHICLE = (7, 1)


def items(n: int, seed: int) -> list[MissionItem]:
    rng = np.random.default_rng(seed)
    return [
        MissionItem.at(
            i,
            MavCmd.NAV_WAYPOINT,
            47 + rng.uniform(-0.1, 0.1),
            8 + rng.uniform(-0.1, 0.1),
            float(rng.uniform(1, 100)),
        )
        for i in range(n)
    ]


def request_frame(seq: int, frame_seq: int = 0, mission_type: int = 0) -> bytes:
    """The bytes a vehicle (pymavlink) sends to ask for item ``seq``."""
    mav = mavlink.MAVLink(None, *VEHICLE)
    mav.seq = frame_seq
    msg = mavlink.MAVLink_mission_request_int_message(*OWN, seq, mission_type)
    return bytes(msg.pack(mav))


def decoded(msg_or_frame: Any) -> dict[str, Any]:
    if isinstance(msg_or_frame, bytes):
        (msg_or_frame,) = mavlink.MAVLink(None, 1, 1).parse_buffer(msg_or_frame)
    return {k: getattr(msg_or_frame, k) for k in msg_or_frame.get_fieldnames()}


def setup(n: int, seed: int) -> tuple[UploadMachine, AnswerAhead, dict[bytes, AnswerAhead]]:
    machine = UploadMachine(items(n, seed), 0, VEHICLE, "uav", 1.5, 3)
    machine.start(0.0)
    table: dict[bytes, AnswerAhead] = {}
    ahead = AnswerAhead(None, VEHICLE, table)
    ahead.arm(machine, OWN)
    return machine, ahead, table


def frame_key_of(data: bytes) -> bytes:
    from mission_export.link.wire import frame_key

    key = frame_key(data)
    assert key is not None
    return key


@pytest.mark.parametrize("seed", range(4))
def test_in_order_requests_are_taken_with_the_machines_answers(seed: int) -> None:
    """Each in-order request is taken once, with a payload that decodes to the item the
    machine itself answers with (the same object); one key at a time is waited for."""
    n = 3 * BATCH + 5
    machine, ahead, table = setup(n, seed)
    rng = np.random.default_rng(seed)
    for seq in range(n):
        assert len(table) == 1
        data = request_frame(seq, int(rng.integers(0, 256)))
        entry = ahead.take(data, frame_key_of(data))
        assert entry is not None and entry.seq == seq
        assert ahead.take(data, frame_key_of(data)) is None  # a repeat goes the ordinary way
        if len(ahead.pending) == BATCH or seq == n - 1:
            pending, ahead.pending = ahead.pending, []
            for raw, taken in pending:
                (request,) = mavlink.MAVLink(None, 1, 1).parse_buffer(raw)
                out = machine.on_message(request, 0.1)
                assert out == [taken.answer] and out[0] is taken.answer
                packed = mavlink.MAVLink(None, *OWN)
                item_frame = bytes(taken.answer.pack(packed))
                assert decoded(item_frame)["seq"] == taken.seq
                body = taken.payload.rstrip(b"\0") or b"\0"
                assert item_frame[10:-2] == body
                ahead.arm(machine, OWN)
    assert machine.next_seq is None
    ahead.arm(machine, OWN)
    assert not table and ahead.installed is None


def test_damaged_wrong_and_other_type_frames_are_not_taken() -> None:
    """A flipped bit, a request for another item, another mission type, or the legacy
    MISSION_REQUEST are left alone (the installed key stays)."""
    _, ahead, table = setup(10, 1)
    good = bytearray(request_frame(0))
    good[11] ^= 0x01  # in the payload: seq 0 -> 256, not the key
    flipped_crc = bytearray(request_frame(0))
    flipped_crc[-1] ^= 0x80
    legacy = bytes(
        mavlink.MAVLink_mission_request_message(*OWN, 0, 0).pack(mavlink.MAVLink(None, *VEHICLE))
    )
    for data in (bytes(good), bytes(flipped_crc), request_frame(1), request_frame(0, 0, 1), legacy):
        key = frame_key_of(data)
        assert ahead.take(data, key) is None
    assert len(table) == 1 and ahead.installed is not None and ahead.installed.seq == 0


def test_rebuilt_when_the_machine_got_ahead_and_not_behind_what_was_answered() -> None:
    """Requests handled the ordinary way move the prepared answers on to the machine's next
    item; answers already sent ahead are not prepared again while the machine catches up."""
    machine, ahead, table = setup(40, 2)
    for seq in range(5):  # the ordinary way (e.g. the vehicle used MISSION_REQUEST)
        machine.on_message(mavlink.MAVLink_mission_request_message(*OWN, seq, 0), 0.1)
        ahead.arm(machine, OWN)
    assert ahead.installed is not None and ahead.installed.seq == 5
    for seq in range(5, 25):
        data = request_frame(seq)
        assert ahead.take(data, frame_key_of(data)) is not None
    pending, ahead.pending = ahead.pending, []
    for raw, _ in pending[:3]:  # the machine sees only some of them, then arms
        (request,) = mavlink.MAVLink(None, 1, 1).parse_buffer(raw)
        machine.on_message(request, 0.2)
        ahead.arm(machine, OWN)
        assert ahead.installed is not None and ahead.installed.seq == 25
    ahead.withdraw()
    assert not table and ahead.installed is None


def test_nothing_prepared_once_the_machine_is_done() -> None:
    """A refused upload (OPERATION_CANCELLED) withdraws every prepared answer."""
    machine, ahead, table = setup(8, 3)
    assert table
    cancel = mavlink.MAVLink_mission_ack_message(*OWN, mavlink.MAV_MISSION_OPERATION_CANCELLED, 0)
    machine.on_message(mavlink.MAVLink_mission_request_int_message(*OWN, 0, 0), 0.1)
    machine.on_message(cancel, 0.2)
    assert machine.done
    ahead.arm(machine, OWN)
    assert not table and ahead.installed is None and not ahead.chain
