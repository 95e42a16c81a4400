"""The upload's tight item loop against pymavlink: the frames it sends, the requests it takes,
where it stops, and that the machine ends where answering each request one by one would."""

from __future__ import annotations

import math
import threading
from typing import Any

import numpy as np
import pytest

from mission_export.items import MavCmd, MavFrame, MissionItem
from mission_export.link import wire
from mission_export.link.item_loop import RUN, ItemPhase
from mission_export.link.mav import mavlink
from mission_export.link.upload import UploadMachine, item_message

OWN = (255, 190)
VEHICLE = (7, 1)
SEEDS = range(8)


def items(n: int, seed: int, mission_type: int = 0) -> list[MissionItem]:
    """Random items, some fields zero or NaN so that payloads are cut at different places."""
    rng = np.random.default_rng(seed)
    out = []
    for i in range(n):
        zero = rng.random(4) < 0.3
        out.append(
            MissionItem(
                seq=i,
                frame=int(rng.choice([MavFrame.GLOBAL_RELATIVE_ALT_INT, MavFrame.MISSION])),
                command=int(rng.choice([MavCmd.NAV_WAYPOINT, MavCmd.DO_CHANGE_SPEED])),
                current=int(i == 0),
                autocontinue=int(rng.integers(0, 2)),
                param1=0.0 if zero[0] else float(rng.uniform(-5, 5)),
                param2=0.0 if zero[1] else float(rng.uniform(0, 10)),
                param3=0.0 if zero[2] else math.nan,
                param4=0.0 if zero[3] else float(rng.uniform(-180, 180)),
                x=0 if zero[0] else int(rng.integers(-(2**31), 2**31)),
                y=int(rng.integers(-(2**31), 2**31)),
                z=float(rng.uniform(-100, 500)),
                mission_type=mission_type,
            )
        )
    return out


def request_frame(
    seq: int,
    frame_seq: int = 0,
    mission_type: int = 0,
    sender: tuple[int, int] = VEHICLE,
    target: tuple[int, int] = OWN,
    legacy: bool = False,
) -> bytes:
    """The bytes a vehicle (pymavlink) sends to ask for item ``seq``."""
    mav = mavlink.MAVLink(None, *sender)
    mav.seq = frame_seq
    cls = (
        mavlink.MAVLink_mission_request_message
        if legacy
        else mavlink.MAVLink_mission_request_int_message
    )
    return bytes(cls(*target, seq, mission_type).pack(mav))


def pymavlink_item_frame(item: MissionItem, frame_seq: int) -> bytes:
    """Our item frame as pymavlink packs it (sender OWN, frame number ``frame_seq``)."""
    mav = mavlink.MAVLink(None, *OWN)
    mav.seq = frame_seq
    return bytes(item_message(item, *VEHICLE).pack(mav))


class FakeIO:
    """Scripted datagrams in, written frames out; pymavlink's MAVLink object for the seq."""

    def __init__(self, incoming: list[bytes]) -> None:
        self.incoming = list(incoming)
        self.written: list[bytes] = []
        self.mav = mavlink.MAVLink(None, *OWN)
        self.lock = threading.Lock()

    def wait(self, seconds: float) -> bool:
        return bool(self.incoming)

    def read(self) -> bytes:
        return self.incoming.pop(0)

    def write(self, frame: Any) -> None:
        self.written.append(bytes(frame))

    def serve(self, phase: ItemPhase, data: bytes) -> tuple[bytes | None, int]:
        return phase.serve(data, self.wait, self.read, self.write, self.mav, self.lock)


def machine_and_phase(
    its: list[MissionItem], mission_type: int = 0
) -> tuple[UploadMachine, ItemPhase, list[tuple[int, int]]]:
    machine = UploadMachine(its, mission_type, VEHICLE, "uav", 1.5, 3)
    machine.start(0.0)
    calls: list[tuple[int, int]] = []

    def account(first: int, last: int) -> None:
        calls.append((first, last))
        machine.on_answered(first, last, 1.0)
        phase.sync(machine)

    phase = ItemPhase(machine, OWN, threading.Lock(), account)
    phase.install({})
    return machine, phase, calls


@pytest.mark.parametrize("seed", SEEDS)
def test_item_payload_is_pymavlinks(seed: int) -> None:
    """wire.item_payload packs exactly the payload of pymavlink's MISSION_ITEM_INT message."""
    for it in items(30, seed, mission_type=seed % 3):
        msg = item_message(it, *VEHICLE)
        frame = bytes(msg.pack(mavlink.MAVLink(None, *OWN)))
        body = wire.item_payload(it, *VEHICLE).rstrip(b"\0") or b"\0"
        assert frame[10:-2] == body


@pytest.mark.parametrize("seed", SEEDS)
def test_in_order_requests_get_pymavlinks_frames(seed: int) -> None:
    """Each in-order request is answered by the frame pymavlink would send for its item, with
    our running frame number (wrapping at 256), until the last item; the machine is told once."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 120))
    mission_type = int(rng.integers(0, 3))
    its = items(n, seed, mission_type)
    machine, phase, calls = machine_and_phase(its, mission_type)
    io = FakeIO([request_frame(s, s % 256, mission_type) for s in range(1, n)])
    io.mav.seq = int(rng.integers(0, 256))
    start_seq = io.mav.seq
    rest, answered = io.serve(phase, request_frame(0, 0, mission_type))
    assert rest is None and answered == n
    assert io.written == [
        pymavlink_item_frame(it, (start_seq + k) % 256) for k, it in enumerate(its)
    ]
    assert io.mav.seq == (start_seq + n) % 256
    assert calls == [(0, n - 1)]
    assert machine.next_seq is None and phase.next == -1 and not machine.done


def test_run_is_cut_for_the_receive_loop() -> None:
    """At most RUN requests are answered per call; the next call goes on where it stopped."""
    n = RUN + 10
    its = items(n, 1)
    _, phase, calls = machine_and_phase(its)
    io = FakeIO([request_frame(s) for s in range(1, n)])
    rest, answered = io.serve(phase, request_frame(0))
    assert rest is None and answered == RUN and phase.next == RUN
    data = io.read()
    assert phase.wants(data)
    _, answered = io.serve(phase, data)
    assert answered == 10 and calls == [(0, RUN - 1), (RUN, n - 1)]
    assert [f[10:-2] for f in io.written] == [pymavlink_item_frame(it, 0)[10:-2] for it in its]


OTHERS = {
    "repeat": lambda: request_frame(2),
    "skip ahead": lambda: request_frame(4),
    "legacy request": lambda: request_frame(3, legacy=True),
    "other vehicle": lambda: request_frame(3, sender=(8, 1)),
    "other component": lambda: request_frame(3, sender=(7, 2)),
    "other ground station": lambda: request_frame(3, target=(255, 191)),
    "other ground sysid": lambda: request_frame(3, target=(254, 190)),
    "other mission type": lambda: request_frame(3, mission_type=1),
    "bad checksum": lambda: request_frame(3)[:-1] + bytes([request_frame(3)[-1] ^ 1]),
    "ack": lambda: bytes(
        mavlink.MAVLink_mission_ack_message(*OWN, 0, 0).pack(mavlink.MAVLink(None, *VEHICLE))
    ),
    "two frames": lambda: request_frame(3) + request_frame(4),
    "mavlink 1": lambda: bytes(
        mavlink.MAVLink_mission_request_int_message(*OWN, 3, 0).pack(
            mavlink.MAVLink(None, *VEHICLE), force_mavlink1=True
        )
    ),
}


@pytest.mark.parametrize("kind", sorted(OTHERS))
def test_anything_but_the_next_request_stops_the_loop(kind: str) -> None:
    """Requests 0..2 are answered; then anything that is not the intact request for item 3
    from this vehicle to us is returned untouched for the ordinary way, the machine having
    been told about 0..2 first."""
    its = items(10, 2)
    machine, phase, calls = machine_and_phase(its)
    other = OTHERS[kind]()
    io = FakeIO([request_frame(1), request_frame(2), other, request_frame(3)])
    rest, answered = io.serve(phase, request_frame(0))
    assert rest == other and answered == 3 and calls == [(0, 2)]
    assert machine.next_seq == 3 and phase.next == 3
    assert not phase.wants(other)
    assert phase.wants(request_frame(3, frame_seq=99))


def test_a_quiet_link_ends_the_loop() -> None:
    """With nothing more to read the loop returns, having told the machine."""
    machine, phase, calls = machine_and_phase(items(10, 3))
    io = FakeIO([request_frame(1)])
    assert io.serve(phase, request_frame(0)) == (None, 2)
    assert calls == [(0, 1)] and machine.next_seq == 2


def test_a_stale_request_is_not_served_once_the_machine_moved() -> None:
    """serve() checks again under the lock: a request the machine no longer waits for goes
    back untouched."""
    machine, phase, calls = machine_and_phase(items(10, 4))
    data = request_frame(0)
    machine.on_message(mavlink.MAVLink_mission_request_int_message(*OWN, 0, 0), 0.5)
    phase.sync(machine)
    io = FakeIO([])
    assert io.serve(phase, data) == (data, 0)
    assert io.written == [] and calls == []


def _request(seq: int, mission_type: int = 0) -> Any:
    return mavlink.MAVLink_mission_request_int_message(*OWN, seq, mission_type)


def _seqs(out: list[Any]) -> list[tuple[str, int]]:
    return [(m.get_type(), getattr(m, "seq", getattr(m, "count", -1))) for m in out]


def _state(m: UploadMachine) -> tuple[Any, ...]:
    error = None if m.error is None else (type(m.error), str(m.error))
    return (m._highest, m._nack, m._attempts, m.deadline, m.done, m.acked, error)


@pytest.mark.parametrize("seed", range(20))
def test_on_answered_ends_where_one_request_at_a_time_does(seed: int) -> None:
    """Random histories (NACKs held, timeouts, re-requests) with in-order runs in between: the
    machine told of each run at once ends in the state of one fed every request, and the
    answers the latter sent for the run are exactly the run's items."""
    rng = np.random.default_rng(seed)
    n = 60
    its = items(n, seed)
    progress_a: list[int] = []
    progress_b: list[int] = []
    a = UploadMachine(its, 0, VEHICLE, "a", 1.5, 50, progress=lambda d, t: progress_a.append(d))
    b = UploadMachine(its, 0, VEHICLE, "a", 1.5, 50, progress=lambda d, t: progress_b.append(d))
    a.start(0.0)
    b.start(0.0)
    now = 0.0
    while a.next_seq is not None:
        now += float(rng.uniform(0.01, 2.0))
        event = rng.integers(0, 4)
        if event == 0:  # a NACK that the machine holds for a timeout
            ack = mavlink.MAVLink_mission_ack_message(*OWN, 1, 0)
            assert _seqs(a.on_message(ack, now)) == _seqs(b.on_message(ack, now))
        elif event == 1 and a._highest >= 0:  # a re-request of an earlier item
            seq = int(rng.integers(0, a._highest + 1))
            assert _seqs(a.on_message(_request(seq), now)) == _seqs(
                b.on_message(_request(seq), now)
            )
        elif event == 2 and now > a.deadline:
            assert _seqs(a.on_timeout(now)) == _seqs(b.on_timeout(now))
        else:  # an in-order run
            first = a.next_seq
            last = min(n - 1, first + int(rng.integers(0, 20)))
            sent = [m for s in range(first, last + 1) for m in b.on_message(_request(s), now)]
            assert [m.seq for m in sent] == list(range(first, last + 1))
            assert a.on_answered(first, last, now) == []
        assert _state(a) == _state(b)
        if a.done:
            break
    assert progress_a[-1:] == progress_b[-1:] and set(progress_a) <= set(progress_b)


def test_on_answered_refuses_what_is_not_the_next_run() -> None:
    """A run that does not start at the next item, or passes the last, is a bug: ValueError."""
    m = UploadMachine(items(5, 0), 0, VEHICLE, "uav 1", 1.5, 3)
    m.start(0.0)
    for first, last in ((1, 2), (0, 5), (2, 1)):
        with pytest.raises(ValueError, match="uav 1"):
            m.on_answered(first, last, 0.1)
