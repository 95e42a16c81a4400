"""Uploads over loopback UDP to a scripted vehicle: every request is answered exactly once,
with the right item, whether the receive thread answers it at once or the machine does."""

from __future__ import annotations

import socket
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

import numpy as np
import pytest

from mission_export.items import MavCmd, MissionItem
from mission_export.link.connection import ConnectionParams, MavConnection
from mission_export.link.mav import mavlink
from mission_export.link.transfer import MissionClient, TransferParams
from mission_export.link.upload import item_message

KEY = bytes(range(32))


class ScriptedVehicle:
    """A bare UDP socket that speaks the vehicle side of an upload from a script (pymavlink
    packs and parses; no mission logic of ours)."""

    def __init__(self, signed: bool = False) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(5.0)
        self.port = self.sock.getsockname()[1]
        self.mav = mavlink.MAVLink(None, 1, 1)
        if signed:
            self.mav.signing.secret_key = KEY
            self.mav.signing.sign_outgoing = True
            self.mav.signing.link_id = 3
        self.peer: tuple[str, int] | None = None
        self.frames: list[bytes] = []

    def send(self, msg: Any) -> None:
        assert self.peer is not None
        self.sock.sendto(bytes(msg.pack(self.mav)), self.peer)

    def recv(self, kind: str) -> Any:
        """The next message of type ``kind`` from the ground (others are skipped)."""
        while True:
            data, self.peer = self.sock.recvfrom(4096)
            for msg in self.mav.parse_buffer(data) or ():
                if msg.get_type() == kind:
                    self.frames.append(data)
                    return msg

    def close(self) -> None:
        self.sock.close()


@contextmanager
def uploading(
    items: list[MissionItem],
    transfer: TransferParams,
    signed: bool = False,
    signing: Any = None,
    taps: tuple[frozenset[str] | None, ...] = (),
) -> Iterator[tuple[ScriptedVehicle, dict[str, Any]]]:
    """A scripted vehicle and our client uploading ``items`` to it from a thread. Yields the
    vehicle and a dict that gets the upload's ``result`` (or its ``error``, a LinkError) once
    the thread ends, and under "taps" the connection's taps (one per entry of ``taps``: the
    message types it wants, None for all); on leaving, waits for the thread and closes the
    vehicle."""
    from gcsplan.errors import LinkError

    vehicle = ScriptedVehicle(signed=signed)
    out: dict[str, Any] = {}

    def upload(client: MissionClient) -> None:
        try:
            out["result"] = client.upload(items)
        except LinkError as exc:
            out["error"] = exc

    try:
        params = ConnectionParams(heartbeat_rate=0)
        with MavConnection(f"udpout:127.0.0.1:{vehicle.port}", params, signing=signing) as conn:
            out["taps"] = [conn.tap(kinds) for kinds in taps]
            client = MissionClient(conn.vehicle(1, 1), transfer)
            thread = threading.Thread(target=upload, args=(client,))
            thread.start()
            try:
                yield vehicle, out
            finally:
                thread.join(timeout=10)
            assert not thread.is_alive()
    finally:
        vehicle.close()


def mission(n: int, seed: int) -> list[MissionItem]:
    rng = np.random.default_rng(seed)
    return [
        MissionItem.at(
            i,
            MavCmd.NAV_WAYPOINT,
            47.0 + rng.uniform(-0.01, 0.01),
            8.0 + rng.uniform(-0.01, 0.01),
            float(rng.uniform(5, 80)),
            param1=float(rng.integers(0, 3)),
        )
        for i in range(n)
    ]


def run_upload(
    items: list[MissionItem],
    repeat: set[int],
    signed: bool = False,
    signing: Any = None,
    taps: tuple[frozenset[str] | None, ...] = (),
) -> tuple[dict[int, int], dict[str, Any], ScriptedVehicle]:
    """Upload ``items``; the vehicle requests each item once, those in ``repeat`` twice in a
    row (it "missed" the first answer). Returns how many times each item arrived, the
    client's result dict (see :func:`uploading`) and the vehicle."""
    transfer = TransferParams(timeout=2.0, attempts=1)
    with uploading(items, transfer, signed, signing, taps) as (vehicle, out):
        count = vehicle.recv("MISSION_COUNT")
        assert count.count == len(items)
        got: dict[int, int] = {}
        for seq in range(len(items)):
            for _ in range(2 if seq in repeat else 1):
                vehicle.send(mavlink.MAVLink_mission_request_int_message(*OURS, seq, 0))
                item = vehicle.recv("MISSION_ITEM_INT")
                assert item.seq == seq
                assert fields(item) == expected_fields(items[seq])
                got[seq] = got.get(seq, 0) + 1
        vehicle.send(mavlink.MAVLink_mission_ack_message(*OURS, 0, 0))
        wait_for(out)
        # Nothing more may come: a request answered twice would show up here.
        vehicle.sock.settimeout(0.3)
        extra = []
        try:
            while True:
                extra.append(vehicle.sock.recv(4096))
        except TimeoutError:
            pass
        assert not [f for f in extra if f[0] == 0xFD and f[7] == 73], "an item was sent twice"
    return got, out, vehicle


def wait_for(out: dict[str, Any], timeout: float = 10.0) -> None:
    """Until the upload thread has put its result or error in ``out``."""
    deadline = time.monotonic() + timeout
    while "result" not in out and "error" not in out and time.monotonic() < deadline:
        time.sleep(0.005)


def fields(msg: Any) -> dict[str, Any]:
    return {name: getattr(msg, name) for name in msg.get_fieldnames()}


def expected_fields(item: MissionItem) -> dict[str, Any]:
    """pymavlink's decoding of the item message we mean to send (float32 on the wire)."""
    (msg,) = mavlink.MAVLink(None, 1, 1).parse_buffer(
        item_message(item, 1, 1).pack(mavlink.MAVLink(None, 255, 190))
    )
    return fields(msg)


@pytest.mark.parametrize("seed", range(3))
def test_each_request_answered_once_with_its_item(seed: int) -> None:
    """In order, each request gets its item once; a repeated request gets it again (once)."""
    rng = np.random.default_rng(seed)
    items = mission(40, seed)
    repeat = {int(s) for s in rng.choice(40, 5, replace=False)}
    got, out, _ = run_upload(items, repeat)
    assert got == {s: 2 if s in repeat else 1 for s in range(40)}
    assert out["result"].acked and out["result"].count == 40


def test_signed_link_answers_every_item_signed() -> None:
    """With signing on, every item still arrives once per request, and every frame we send is
    signed (the unsigned fast path stays off)."""
    from mission_export.link.signing import SigningParams, connection_signing

    items = mission(12, 7)
    hook = connection_signing(SigningParams(key=KEY, link_id=1))
    got, out, vehicle = run_upload(items, {3}, signed=True, signing=hook)
    assert got == {s: 2 if s == 3 else 1 for s in range(12)}
    assert out["result"].acked
    assert vehicle.frames and all(f[0] == 0xFD and f[2] & 0x01 for f in vehicle.frames)


@pytest.mark.parametrize(
    ("kinds", "fast"),
    [
        (frozenset({"HEARTBEAT", "MISSION_ACK"}), True),
        (None, False),
        (frozenset({"MISSION_REQUEST_INT"}), False),
    ],
)
def test_a_tap_keeps_the_item_loop_unless_it_wants_the_requests(
    kinds: frozenset[str] | None, fast: bool, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A tap for other message types leaves the upload its item loop, and receives only its
    types; a tap for everything, or for the requests, sees every request, parsed (no loop)."""
    from mission_export.link import item_loop

    served: list[int] = []
    serve = item_loop.ItemPhase.serve

    def counting(self: Any, *args: Any, **kwargs: Any) -> Any:
        served.append(1)
        return serve(self, *args, **kwargs)

    monkeypatch.setattr(item_loop.ItemPhase, "serve", counting)
    items = mission(30, 4)
    got, out, _ = run_upload(items, set(), taps=(kinds,))
    assert got == dict.fromkeys(range(30), 1) and out["result"].acked
    assert bool(served) == fast
    seen = []
    while not out["taps"][0].empty():
        seen.append(out["taps"][0].get().get_type())
    if kinds is not None:
        assert set(seen) <= kinds
    if not fast:
        assert seen.count("MISSION_REQUEST_INT") == 30


def test_vehicle_that_goes_silent_mid_upload_times_out_naming_the_item() -> None:
    """Requests answered ahead do not hold off the timeout: a vehicle that stops asking after
    item 9 ends the upload with a timeout waiting for item 10."""
    from mission_export.link.results import TransferTimeout

    items = mission(40, 3)
    transfer = TransferParams(timeout=0.2, retries=1, attempts=1)
    with uploading(items, transfer) as (vehicle, out):
        vehicle.recv("MISSION_COUNT")
        for seq in range(10):
            vehicle.send(mavlink.MAVLink_mission_request_int_message(*OURS, seq, 0))
            assert vehicle.recv("MISSION_ITEM_INT").seq == seq
    assert isinstance(out.get("error"), TransferTimeout)
    assert "item 10" in str(out["error"])


def scripted_requests(n: int, rng: np.random.Generator) -> list[tuple[int, tuple[int, int]]]:
    """A vehicle's requests, mostly in order, with re-requests (a lost or late item), stale
    requests of earlier and later items, and requests addressed to another ground station."""
    out: list[tuple[int, tuple[int, int]]] = []
    highest = -1
    while highest < n - 1:
        r = rng.random()
        if r < 0.1 and highest >= 0:
            out.append((highest, OURS))  # our item was lost: asked again
        elif r < 0.15 and highest >= 0:
            out.append((int(rng.integers(0, highest + 1)), OURS))  # a late duplicate
        elif r < 0.2 and highest + 2 < n:
            out.append((int(rng.integers(highest + 2, n)), OURS))  # stale, from later on
        elif r < 0.25:
            out.append((highest + 1, (255, 191)))  # for another ground station
        else:
            highest += 1
            out.append((highest, OURS))
    return out


OURS = (255, 190)


def answered_by_protocol(script: list[tuple[int, tuple[int, int]]]) -> list[int | None]:
    """What mavlink.io's client answers each request with (independent of our code): its item
    when addressed to us and not beyond the item after the highest requested, else nothing."""
    out: list[int | None] = []
    highest = -1
    for seq, target in script:
        if target != OURS or seq > highest + 1:
            out.append(None)
        else:
            highest = max(highest, seq)
            out.append(seq)
    return out


@pytest.mark.parametrize("seed", range(6))
def test_scripted_duplicates_out_of_order_and_foreign_requests(seed: int) -> None:
    """Against a scripted UDP vehicle sending duplicates, re-requests, stale out-of-order and
    foreign-target requests, every request gets exactly the protocol's answer: its item or,
    for a stale later item or another ground station's request, nothing."""
    rng = np.random.default_rng(100 + seed)
    n = 80
    items = mission(n, seed)
    script = scripted_requests(n, rng)
    want = answered_by_protocol(script)
    with uploading(items, TransferParams(timeout=2.0, attempts=1)) as (vehicle, out):
        vehicle.recv("MISSION_COUNT")
        got: list[int | None] = []
        for (seq, target), expect in zip(script, want, strict=True):
            vehicle.send(mavlink.MAVLink_mission_request_int_message(*target, seq, 0))
            if expect is None:
                got.append(None)  # checked by the next answer: nothing may come first
                continue
            item = vehicle.recv("MISSION_ITEM_INT")
            assert fields(item) == expected_fields(items[item.seq])
            got.append(item.seq)
        vehicle.send(mavlink.MAVLink_mission_ack_message(*OURS, 0, 0))
        wait_for(out)
        vehicle.sock.settimeout(0.2)
        with pytest.raises(TimeoutError):
            vehicle.recv("MISSION_ITEM_INT")
    assert got == want
    assert out["result"].acked and out["result"].count == n


def test_lost_request_is_recovered_by_the_resent_item() -> None:
    """A request for item 31 lost on its way to us is recovered by the client's resend of item
    30 (the highest requested) after its timeout, and the upload goes on in order."""
    items = mission(60, 9)
    transfer = TransferParams(timeout=0.15, retries=3, attempts=1)
    with uploading(items, transfer) as (vehicle, out):
        vehicle.recv("MISSION_COUNT")
        for seq in range(60):
            if seq == 31:  # request 31 "lost": the vehicle hears item 30 again instead
                assert vehicle.recv("MISSION_ITEM_INT").seq == 30
            vehicle.send(mavlink.MAVLink_mission_request_int_message(*OURS, seq, 0))
            assert vehicle.recv("MISSION_ITEM_INT").seq == seq
        vehicle.send(mavlink.MAVLink_mission_ack_message(*OURS, 0, 0))
    assert out["result"].acked
