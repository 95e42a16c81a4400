"""An in-memory vehicle and link for protocol tests, on a virtual clock.

``FakeVehicle`` is a vehicle-side mission protocol written for these tests from the mavlink.io
description (not from the client code): atomic (PX4-like) or in-place (ArduPilot-like) storage,
its own item re-request timer, and knobs for the misbehaviours the tests need. ``FakeLink`` joins
it to the client as a discrete-event simulation: every message is packed to MAVLink 2 bytes and
parsed back (so float32 rounding and extension fields are real), may be lost, duplicated or
delayed (seeded), and time moves only when both sides are waiting.
"""

from __future__ import annotations

import heapq
import itertools
import math
import threading
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
import pytest

from mission_export.clock import VirtualClock
from mission_export.items import MavCmd, MavFrame, MissionItem
from mission_export.link.mav import mavlink

ACCEPTED = mavlink.MAV_MISSION_ACCEPTED


class _Sink:
    def __init__(self) -> None:
        self.chunks: list[bytes] = []

    def write(self, buf: bytes) -> None:
        self.chunks.append(bytes(buf))


class Wire:
    """One direction of a MAVLink 2 byte stream between two endpoints."""

    def __init__(self, src_system: int, src_component: int) -> None:
        self.sink = _Sink()
        self.tx = mavlink.MAVLink(self.sink, srcSystem=src_system, srcComponent=src_component)
        self.rx = mavlink.MAVLink(None)
        self.rx.robust_parsing = True

    def carry(self, msg: Any) -> list[Any]:
        self.tx.send(msg)
        buf = b"".join(self.sink.chunks)
        self.sink.chunks.clear()
        return [m for m in (self.rx.parse_buffer(buf) or []) if m.get_type() != "BAD_DATA"]


@dataclass
class FakeVehicle:
    """Vehicle side of the mission protocol (see module docstring).

    Knobs: ``storage`` "atomic" or "inplace"; ``silent`` (never answers); ``nack_count`` (code
    answered to MISSION_COUNT, ``nack_count_times`` times or always); ``spurious_nack`` ((seq,
    code): a NACK after that item, then the upload goes on, as PX4 answers a late duplicate
    MISSION_COUNT); ``nack_list_once`` (code answered once to MISSION_REQUEST_LIST);
    ``nack_item`` ((seq, code): answered to that item, ends the upload); ``die_after`` (stops
    answering after that many items of an upload); ``legacy`` (requests with MISSION_REQUEST);
    ``nack_out_of_sequence`` (ArduPilot-style NACK INVALID_SEQUENCE on an unexpected item);
    ``reack_duplicate_last`` (PX4-style: a repeated last item after completion is ACKed again);
    ``alter`` (function applied to each stored item); ``ack_clear_only`` (ACKs a clear but keeps
    the items); ``clear_result`` (answer to a clear); ``command_result`` per command id.
    """

    sysid: int = 1
    storage: str = "atomic"
    silent: bool = False
    nack_count: int | None = None
    nack_count_times: int | None = None
    spurious_nack: tuple[int, int] | None = None
    nack_list_once: int | None = None
    nack_item: tuple[int, int] | None = None
    die_after: int | None = None
    legacy: bool = False
    nack_out_of_sequence: bool = False
    reack_duplicate_last: bool = True
    alter: Any = None
    ack_clear_only: bool = False
    clear_result: int = ACCEPTED
    supports_set_current_command: bool = True
    command_result: dict[int, int] = field(default_factory=dict)
    item_timeout: float = 0.25
    retries: int = 5
    stored: dict[int, list[MissionItem]] = field(default_factory=lambda: {0: [], 1: [], 2: []})
    current: int = 0
    log: list[str] = field(default_factory=list)
    commands: list[Any] = field(default_factory=list)

    def __post_init__(self) -> None:
        self._rx: dict[str, Any] | None = None
        self._done: tuple[int, int] | None = None  # (type, count) of the last completed upload
        self.deadline: float | None = None
        self.dead = False

    # -- helpers --------------------------------------------------------------------------

    def _ack(self, code: int, mission_type: int) -> Any:
        return mavlink.MAVLink_mission_ack_message(255, 190, code, mission_type)

    def _request(self, seq: int, mission_type: int) -> Any:
        if self.legacy:
            return mavlink.MAVLink_mission_request_message(255, 190, seq, mission_type)
        return mavlink.MAVLink_mission_request_int_message(255, 190, seq, mission_type)

    def _end_rx(self) -> None:
        self._rx = None
        self.deadline = None

    # -- events ---------------------------------------------------------------------------

    def handle(self, msg: Any, now: float) -> list[Any]:
        if self.silent or self.dead:
            return []
        kind = msg.get_type()
        mt = int(getattr(msg, "mission_type", 0))
        self.log.append(kind)
        if kind == "MISSION_COUNT":
            return self._on_count(int(msg.count), mt, now)
        if kind == "MISSION_ITEM_INT":
            return self._on_item(msg, mt, now)
        if kind == "MISSION_REQUEST_LIST":
            if self.nack_list_once is not None:
                code, self.nack_list_once = self.nack_list_once, None
                return [self._ack(code, mt)]
            return [mavlink.MAVLink_mission_count_message(255, 190, len(self.stored[mt]), mt)]
        if kind in ("MISSION_REQUEST_INT", "MISSION_REQUEST"):
            items = self.stored[mt]
            if int(msg.seq) >= len(items):
                return [self._ack(mavlink.MAV_MISSION_INVALID_SEQUENCE, mt)]
            it = items[int(msg.seq)]
            return [
                mavlink.MAVLink_mission_item_int_message(
                    255,
                    190,
                    it.seq,
                    it.frame,
                    it.command,
                    int(it.seq == self.current),
                    it.autocontinue,
                    it.param1,
                    it.param2,
                    it.param3,
                    it.param4,
                    it.x,
                    it.y,
                    it.z,
                    mt,
                )
            ]
        if kind == "MISSION_CLEAR_ALL":
            if self.clear_result != ACCEPTED:
                return [self._ack(self.clear_result, mt)]
            if not self.ack_clear_only:
                for t in (0, 1, 2) if mt == 255 else (mt,):
                    self.stored[t] = []
            return [self._ack(ACCEPTED, mt)]
        if kind == "MISSION_SET_CURRENT":
            return self._set_current(int(msg.seq))
        if kind == "COMMAND_LONG":
            self.commands.append(msg)
            cmd = int(msg.command)
            if cmd == mavlink.MAV_CMD_DO_SET_MISSION_CURRENT:
                if not self.supports_set_current_command:
                    return [
                        mavlink.MAVLink_command_ack_message(cmd, mavlink.MAV_RESULT_UNSUPPORTED)
                    ]
                out = self._set_current(int(msg.param1))
                ok = out and out[0].get_type() == "MISSION_CURRENT"
                res = mavlink.MAV_RESULT_ACCEPTED if ok else mavlink.MAV_RESULT_DENIED
                return [mavlink.MAVLink_command_ack_message(cmd, res), *out]
            result = self.command_result.get(cmd, mavlink.MAV_RESULT_ACCEPTED)
            if result < 0:
                return []
            return [mavlink.MAVLink_command_ack_message(cmd, result)]
        return []

    def _set_current(self, seq: int) -> list[Any]:
        if seq >= len(self.stored[0]):
            return [
                mavlink.MAVLink_statustext_message(
                    mavlink.MAV_SEVERITY_ERROR, b"Unknown Mission seq id"
                )
            ]
        self.current = seq
        return [mavlink.MAVLink_mission_current_message(seq, len(self.stored[0]))]

    def _on_count(self, count: int, mt: int, now: float) -> list[Any]:
        if self.nack_count is not None and self.nack_count_times != 0:
            if self.nack_count_times is not None:
                self.nack_count_times -= 1
            return [self._ack(self.nack_count, mt)]
        if count == 0:
            self.stored[mt] = []
            self._done = (mt, 0)
            self._end_rx()
            return [self._ack(ACCEPTED, mt)]
        self._rx = {"type": mt, "count": count, "next": 0, "items": [], "attempts": 1}
        self._done = None
        self.deadline = now + self.item_timeout
        return [self._request(0, mt)]

    def _on_item(self, msg: Any, mt: int, now: float) -> list[Any]:
        rx = self._rx
        seq = int(msg.seq)
        if rx is None or rx["type"] != mt:
            if self._done == (mt, seq + 1) and self.reack_duplicate_last:
                return [self._ack(ACCEPTED, mt)]
            return []
        if seq != rx["next"]:
            out = []
            if self.nack_out_of_sequence:
                out.append(self._ack(mavlink.MAV_MISSION_INVALID_SEQUENCE, mt))
            if seq != rx["next"] - 1:
                out.append(self._request(rx["next"], mt))
            return out
        item = MissionItem(
            seq=seq,
            frame=int(msg.frame),
            command=int(msg.command),
            current=int(msg.current),
            autocontinue=int(msg.autocontinue),
            param1=float(msg.param1),
            param2=float(msg.param2),
            param3=float(msg.param3),
            param4=float(msg.param4),
            x=int(msg.x),
            y=int(msg.y),
            z=float(msg.z),
            mission_type=mt,
        )
        if self.alter is not None:
            item = self.alter(item)
        if self.nack_item is not None and self.nack_item[0] == seq:
            self._end_rx()
            return [self._ack(self.nack_item[1], mt)]
        if self.storage == "inplace":
            store = self.stored[mt]
            if seq < len(store):
                store[seq] = item
            else:
                store.append(item)
        rx["items"].append(item)
        rx["next"] += 1
        rx["attempts"] = 1
        if self.die_after is not None and rx["next"] >= self.die_after:
            self.dead = True
            self._end_rx()
            return []
        if rx["next"] == rx["count"]:
            if self.storage == "atomic":
                self.stored[mt] = list(rx["items"])
            else:
                del self.stored[mt][rx["count"] :]
            self._done = (mt, rx["count"])
            self._end_rx()
            return [self._ack(ACCEPTED, mt)]
        self.deadline = now + self.item_timeout
        if self.spurious_nack is not None and self.spurious_nack[0] == seq:
            return [self._ack(self.spurious_nack[1], mt), self._request(rx["next"], mt)]
        return [self._request(rx["next"], mt)]

    def on_timer(self, now: float) -> list[Any]:
        rx = self._rx
        if rx is None:
            self.deadline = None
            return []
        if rx["attempts"] > self.retries:
            self._end_rx()  # give up silently, like a vehicle whose GCS vanished
            return []
        rx["attempts"] += 1
        self.deadline = now + self.item_timeout
        return [self._request(rx["next"], rx["type"])]


class FakeLink:
    """The client's Link to a FakeVehicle, with seeded loss, duplication and reordering."""

    def __init__(
        self,
        vehicle: FakeVehicle,
        clock: VirtualClock | None = None,
        seed: int = 0,
        loss: float = 0.0,
        duplicate: float = 0.0,
        reorder: float = 0.0,
        latency: float = 0.005,
        drop_down: Any = None,
    ) -> None:
        self.vehicle = vehicle
        self.clock = clock or VirtualClock()
        self.name = f"fake vehicle {vehicle.sysid}"
        self.target_system = vehicle.sysid
        self.target_component = 1
        self.transfer_lock = threading.Lock()
        self.rng = np.random.default_rng(seed)
        self.loss, self.duplicate, self.reorder, self.latency = loss, duplicate, reorder, latency
        self.drop_down = drop_down
        self.up = Wire(255, 190)
        self.down = Wire(vehicle.sysid, 1)
        self._to_vehicle: list[tuple[float, int, Any]] = []
        self._to_gcs: list[tuple[float, int, Any]] = []
        self._n = itertools.count()
        self.sent: list[Any] = []
        self.received: list[Any] = []

    def _schedule(self, queue: list[tuple[float, int, Any]], msg: Any, now: float) -> None:
        if self.rng.random() < self.loss:
            return
        copies = 2 if self.rng.random() < self.duplicate else 1
        for _ in range(copies):
            delay = self.latency
            if self.rng.random() < self.reorder:
                delay += self.rng.uniform(2, 20) * self.latency
            heapq.heappush(queue, (now + delay, next(self._n), msg))

    def send(self, msg: Any) -> None:
        self.sent.append(msg)
        for m in self.up.carry(msg):
            self._schedule(self._to_vehicle, m, self.clock.monotonic())

    def _vehicle_out(self, out: list[Any], now: float) -> None:
        for msg in out:
            for m in self.down.carry(msg):
                if self.drop_down is not None and self.drop_down(m):
                    continue
                self._schedule(self._to_gcs, m, now)

    def recv(self, timeout: float) -> Any | None:
        clock = self.clock
        deadline = clock.monotonic() + timeout
        while True:
            t_gcs = self._to_gcs[0][0] if self._to_gcs else math.inf
            t_msg = self._to_vehicle[0][0] if self._to_vehicle else math.inf
            t_timer = self.vehicle.deadline if self.vehicle.deadline is not None else math.inf
            t = min(t_gcs, t_msg, t_timer)
            now = clock.monotonic()
            if t > deadline:
                clock.advance(max(0.0, deadline - now))
                return None
            clock.advance(max(0.0, t - now))
            now = clock.monotonic()
            if t == t_gcs:
                msg = heapq.heappop(self._to_gcs)[2]
                self.received.append(msg)
                return msg
            if t == t_msg:
                msg = heapq.heappop(self._to_vehicle)[2]
                self._vehicle_out(self.vehicle.handle(msg, now), now)
            else:
                self._vehicle_out(self.vehicle.on_timer(now), now)

    def drain(self) -> int:
        return 0


def waypoints(n: int, seed: int = 0, mission_type: int = 0) -> list[MissionItem]:
    """``n`` seeded items: waypoints (holds, NaN yaw), speed changes; fence vertices if type 1."""
    rng = np.random.default_rng(seed)
    items: list[MissionItem] = []
    for i in range(n):
        lat, lon, alt = (
            47.39 + rng.uniform(-0.01, 0.01),
            8.54 + rng.uniform(-0.01, 0.01),
            rng.uniform(5, 120),
        )
        if mission_type == 1:
            it = MissionItem.at(
                i, MavCmd.FENCE_POLYGON_VERTEX_EXCLUSION, lat, lon, 0.0, param1=float(n)
            )
            items.append(replace(it, mission_type=1))
        elif i % 5 == 3:
            items.append(
                MissionItem(
                    seq=i,
                    frame=MavFrame.MISSION,
                    command=MavCmd.DO_CHANGE_SPEED,
                    param1=1.0,
                    param2=float(rng.uniform(1, 12)),
                    param3=-1.0,
                )
            )
        else:
            items.append(
                MissionItem.at(
                    i,
                    MavCmd.NAV_WAYPOINT,
                    lat,
                    lon,
                    alt,
                    param1=float(rng.uniform(0, 5)),
                    param2=2.0,
                    param4=math.nan,
                )
            )
    return items


@pytest.fixture
def clock() -> VirtualClock:
    """A fresh virtual clock."""
    return VirtualClock()


class Fakes:
    """The fakes of this module, handed to tests by the ``fakes`` fixture."""

    Vehicle = FakeVehicle
    Link = FakeLink
    waypoints = staticmethod(waypoints)


@pytest.fixture
def fakes() -> Fakes:
    """FakeVehicle, FakeLink and the seeded item generator."""
    return Fakes()
