"""The item phase of an upload, answered in a tight loop on the receive thread.

In an upload the vehicle asks for item 0, 1, 2, ... and waits for each answer, so every
microsecond between a request's arrival and its item's departure is paid once per item.
Decoding the request into a message object, routing it to the vehicle's link, running the
upload state machine and packing the item costs Python some 50 µs; a vehicle answering in a
few microseconds (MAVSDK, PX4 SITL) then waits on us most of the time.

While an upload is in its item phase on an unsigned link, :meth:`ItemPhase.serve` therefore
runs a loop of its own: read a datagram, recognise the request for the next item of this
upload by its bytes (a precomputed prefix and suffix, the item number, the checksum), send the
item's frame (packed ahead; only our sequence number and the checksum are filled in), and go
on. It keeps no per-item objects and takes the send lock only around each send. Anything else
ends the loop and goes the ordinary way, after the machine has been told what was answered
(:meth:`~mission_export.link.upload.UploadMachine.on_answered`, one call for the whole run):
an ACK or NACK, a re-request or a request out of order, the legacy MISSION_REQUEST, another
vehicle's or another ground station's frame, a damaged or signed frame, a quiet link
(:data:`QUIET`). So the machine sees exactly the requests it would have seen, in the same
order, and its answers are the ones it would have sent: the item requested after the highest
one requested so far is always that item, whatever else happened.

The loop holds the exchange's lock while it runs (at most :data:`RUN` requests or
:data:`QUIET` of silence), so the machine's timeouts never act on a deadline that answered
requests have moved.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import Any

from fastcrc.crc16 import mcrf4xx

from . import wire

__all__ = ["QUIET", "RUN", "ItemPhase"]

#: Real seconds without a datagram after which the loop hands the link back (a lost item or
#: request: the vehicle's re-request and the machine's resend take the ordinary way).
QUIET = 0.02

#: Most requests answered in one run of the loop before it returns to the receive loop (which
#: sends our heartbeat on time) and the machine is told.
RUN = 256

#: Item frames packed ahead of the request for them.
AHEAD = 8

_REQUEST_INT = wire.FORMATS[51]
_ITEM_INT = wire.FORMATS[73]
#: The first five bytes of an unsigned MAVLink 2 frame by payload length (sequence number 0).
_LEADS = [bytes((wire.MAGIC_V2, n, 0, 0, 0)) for n in range(256)]


class _CrcStarts:
    """CRC-16/MCRF4XX states after ``len, incompat, compat, seq`` of an unsigned MAVLink 2
    frame, by payload length and then sequence number (the checksum skips the magic byte)."""

    def __init__(self) -> None:
        self._by_len: dict[int, list[int]] = {}

    def __getitem__(self, n: int) -> list[int]:
        states = self._by_len.get(n)
        if states is None:
            states = self._by_len[n] = [mcrf4xx(bytes((n, 0, 0, s))) for s in range(256)]
        return states


_STARTS = _CrcStarts()


class ItemPhase:
    """Fast answers to the in-order item requests of one upload from one vehicle.

    Parameters
    ----------
    machine : UploadMachine
        The upload; its ``items``, ``mission_type``, ``target`` and ``next_seq`` are read.
    own : (int, int)
        Our system and component ids (the requests' targets, the items' senders).
    lock : threading.Lock
        The exchange's lock, under which the machine runs.
    account : callable
        ``account(first, last)``: requests for items ``first..last`` arrived in order and were
        answered; called with ``lock`` held, at the end of each run of the loop.

    Attributes
    ----------
    key : bytes
        Bytes 5..9 of the requests waited for (vehicle ids and message id): the connection's
        table of phases is keyed by them.
    next : int
        Item whose request is waited for, or -1 when none is (phase over).
    """

    def __init__(
        self,
        machine: Any,
        own: tuple[int, int],
        lock: threading.Lock,
        account: Callable[[int, int], None],
    ) -> None:
        sysid, compid = machine.target
        mission_type = int(machine.mission_type)
        self.items = machine.items
        self.count = len(self.items)
        self.target = (sysid, compid)
        self.own = own
        self.lock = lock
        self.account = account
        msgid = _REQUEST_INT.msgid
        self.key = bytes((sysid, compid, msgid & 0xFF, msgid >> 8 & 0xFF, msgid >> 16))
        # The request's payload after the item number: our ids and the mission type, trailing
        # zeros cut off as a MAVLink 2 sender does.
        if not (own[0] and own[1]):
            raise ValueError(f"own ids {own} must be non-zero")
        self.suffix = bytes(own) + (bytes((mission_type,)) if mission_type else b"")
        self.length = 12 + len(self.suffix) + 2
        self.next = -1 if machine.next_seq is None else int(machine.next_seq)
        self._frames: list[bytearray] = []
        self._tails: list[bytes] = []
        self._starts: list[list[int]] = []
        self._table: dict[bytes, ItemPhase] | None = None
        msgid = _ITEM_INT.msgid
        #: Bytes 5..9 of our item frames: our ids and the message id.
        self._ids = bytes((*own, msgid & 0xFF, msgid >> 8 & 0xFF, msgid >> 16))
        self._prepare(min(self.count, max(self.next, 0) + AHEAD))

    # -- set-up -------------------------------------------------------------------------------

    def _prepare(self, upto: int) -> None:
        """Pack the item frames up to (not including) ``upto``: each frame whole but for our
        sequence number and the checksum, and the bytes the checksum covers after them."""
        frames, tails, starts = self._frames, self._tails, self._starts
        ids = self._ids
        extra = _ITEM_INT.extra
        payload = wire.item_payload
        target_system, target_component = self.target
        for item in self.items[len(frames) : upto]:
            tail = ids + (payload(item, target_system, target_component).rstrip(b"\0") or b"\0")
            n = len(tail) - 5
            frames.append(bytearray(_LEADS[n] + tail + b"\0\0"))
            tails.append(tail + extra)
            starts.append(_STARTS[n])

    def install(self, table: dict[bytes, ItemPhase]) -> None:
        """Wait for requests: enter this phase in the connection's ``table``."""
        self._table = table
        if self.next >= 0:
            table[self.key] = self

    def sync(self, machine: Any) -> None:
        """Follow ``machine`` after it handled an event (called with the lock held)."""
        nxt = None if machine.done else machine.next_seq
        if nxt is None:
            self.withdraw()
        else:
            self.next = int(nxt)

    def withdraw(self) -> None:
        """Wait for nothing any more (the exchange ended or every item was requested)."""
        self.next = -1
        table = self._table
        if table is not None and table.get(self.key) is self:
            del table[self.key]

    # -- the loop -----------------------------------------------------------------------------

    def wants(self, data: bytes) -> bool:
        """Whether ``data`` is, byte for byte, the intact request for the next item."""
        nxt = self.next
        return (
            nxt >= 0
            and len(data) == self.length
            and data[0] == 0xFD
            and not data[2]
            and data[10] | data[11] << 8 == nxt
            and data.startswith(self.key, 5)
            and data.endswith(self.suffix, 0, -2)
            and mcrf4xx(_REQUEST_INT.extra, mcrf4xx(data[1:-2])) == data[-2] | data[-1] << 8
        )

    def serve(
        self,
        data: bytes,
        wait: Callable[[float], bool],
        read: Callable[[], bytes],
        write: Callable[[Any], None],
        mav: Any,
        send_lock: threading.Lock,
    ) -> tuple[bytes | None, int]:
        """Answer ``data`` and the in-order requests that follow it (receive thread).

        ``data`` should satisfy :meth:`wants` (it is checked again under the lock). ``wait``,
        ``read`` and ``write`` are the connection's transport primitives; ``mav`` is
        pymavlink's MAVLink object, whose frame sequence number is used and advanced under
        ``send_lock``.

        Returns
        -------
        rest : bytes or None
            A datagram that is not the next request (for the ordinary way), or None.
        answered : int
            Requests answered.
        """
        first = self.next
        count = self.count
        length, key, suffix = self.length, self.key, self.suffix
        frames, tails, starts = self._frames, self._tails, self._starts
        request_extra = _REQUEST_INT.extra
        nxt = first
        rest: bytes | None = None
        sent_bytes = 0
        with self.lock:
            if not self.wants(data):  # the machine moved on meanwhile
                return data, 0
            try:
                while True:
                    # `data` is the request for item `nxt`: send its item.
                    if nxt >= len(frames):
                        self._prepare(min(count, nxt + AHEAD))
                    frame = frames[nxt]
                    with send_lock:
                        s = mav.seq
                        crc = mcrf4xx(tails[nxt], starts[nxt][s])
                        frame[4] = s
                        frame[-2] = crc & 0xFF
                        frame[-1] = crc >> 8
                        write(frame)
                        mav.seq = (s + 1) & 0xFF
                    sent_bytes += len(frame)
                    nxt += 1
                    if nxt == count or nxt - first >= RUN:
                        break  # the next message is the ACK, or it is time to report
                    if len(frames) < count and len(frames) < nxt + AHEAD:
                        self._prepare(len(frames) + 1)  # while the vehicle stores the item
                    if not wait(QUIET):
                        break
                    data = read()
                    if not (
                        len(data) == length
                        and data[0] == 0xFD
                        and not data[2]
                        and data[10] | data[11] << 8 == nxt
                        and data.startswith(key, 5)
                        and data.endswith(suffix, 0, -2)
                        and mcrf4xx(request_extra, mcrf4xx(data[1:-2])) == data[-2] | data[-1] << 8
                    ):
                        rest = data or None
                        break
            except OSError:
                pass  # the socket is closing: the receive loop sees it next
            finally:
                answered = nxt - first
                mav.total_packets_sent += answered
                mav.total_bytes_sent += sent_bytes
                self.next = nxt
                if answered:
                    self.account(first, nxt - 1)
        return rest, answered
