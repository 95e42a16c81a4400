"""Answers sent ahead of the protocol machine: an upload's item requests answered on arrival.

In an upload the vehicle asks for item 0, 1, 2, ... and waits for each. Decoding a request,
routing it, running the state machine and packing the item costs Python tens of microseconds
per item, which the vehicle waits through every time. But the requests of an in-order upload are
known in advance, byte for byte (all but the vehicle's own sequence number and the checksum):
so the answers are prepared ahead, a few dozen at a time, and when the receive thread sees the
exact frame of the next request it sends the prepared item at once. The request is still handed
to the machine, in order, a batch at a time (:data:`BATCH`, or as soon as the link goes quiet or
any other message arrives), and the machine's own answer, the same object, is not sent again.

This changes *when* the machine sees a request, never what is sent: the prepared answer for
request ``k`` is exactly what the machine returns for it, because the machine answers the request
for the item after the highest one requested with that item, whatever else happened (a re-request,
a held NACK, a resend on timeout). Anything else (another request, a NACK, an ACK, the legacy
MISSION_REQUEST, a damaged or signed frame) goes the ordinary way, after the batch.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Iterator
from typing import Any

from . import wire

__all__ = ["BATCH", "AnswerAhead", "Prepared"]

#: Answered requests handed to the machine at once (and answers prepared ahead, twice that).
#: Larger batches measured faster (bench/link.py: 64 over 16 over 4); the progress display
#: then moves in steps of up to this many items.
BATCH = 64


class Prepared:
    """One answer, ready to go when its request's frame arrives.

    Attributes
    ----------
    key : bytes
        :func:`mission_export.link.wire.message_key` of the request as the vehicle sends it.
    seq : int
        Item number the request asks for.
    request : pymavlink message
        The request (handed to the machine in place of decoding the frame).
    request_format, answer_format : WireFormat
        Their wire formats.
    answer : pymavlink message
        The machine's own answer object.
    payload : bytes
        The answer's packed payload.
    """

    __slots__ = ("answer", "answer_format", "key", "payload", "request", "request_format", "seq")

    def __init__(self, seq: int, request: Any, answer: Any, sender: tuple[int, int]) -> None:
        key = wire.message_key(request, *sender)
        packed = wire.pack(answer)
        if key is None or packed is None:
            raise ValueError(f"no wire format for {request.get_type()} / {answer.get_type()}")
        self.seq = seq
        self.key = key
        self.request = request
        self.request_format = wire.FORMATS[request.get_msgId()]
        self.answer = answer
        self.answer_format, self.payload = packed


class AnswerAhead:
    """The answers prepared for one vehicle link during one exchange, and the requests already
    answered but not yet handed to the machine.

    ``table`` is the connection's map from request key to the AnswerAhead waiting for it; at
    most one key per link is in it (the next request's).
    """

    def __init__(self, link: Any, sender: tuple[int, int], table: dict[bytes, AnswerAhead]):
        self.link = link
        self.sender = sender
        self.table = table
        self.installed: Prepared | None = None
        self.chain: deque[Prepared] = deque()
        self.pending: list[tuple[bytes, Prepared]] = []
        #: Highest item answered ahead so far.
        self.last_taken = -1
        self._source: Iterator[tuple[int, Any, Any]] | None = None

    def arm(self, machine: Any, own: tuple[int, int]) -> None:
        """Bring the prepared answers in line with ``machine`` after it handled an event.

        Called under the exchange's lock. While answered requests wait for the machine, or the
        answer installed is for the request the machine expects or a later one (answered ones
        still on their way to it), the chain stands and is only topped up; if the machine got
        ahead of it (a request took the ordinary way), it is rebuilt from the machine.
        """
        want = None if machine.done else machine.next_seq
        if want is None:
            self.withdraw()
            return
        if self.pending:
            return
        # Requests answered ahead are the vehicle's already, even before the machine saw them.
        start = max(want, self.last_taken + 1)
        current = self.installed
        if current is None or current.seq < start:
            self.withdraw()
            self._source = machine.expected(own, start)
            self.top_up()
            self.install_next()
        elif len(self.chain) < BATCH:
            self.top_up()

    def top_up(self) -> None:
        """Prepare answers until :data:`BATCH` twice over are ready (or the upload's end)."""
        source = self._source
        if source is None:
            return
        while len(self.chain) < 2 * BATCH:
            nxt = next(source, None)
            if nxt is None:
                self._source = None
                return
            self.chain.append(Prepared(*nxt, self.sender))

    def install_next(self) -> None:
        """Wait for the next prepared request (none once the chain is empty)."""
        self.installed = self.chain.popleft() if self.chain else None
        if self.installed is not None:
            self.table[self.installed.key] = self

    def take(self, data: bytes, key: bytes) -> Prepared | None:
        """The prepared answer for frame ``data`` (key ``key``) if it is the intact request
        waited for; it is then withdrawn from the table, the next one installed, and the
        request queued for the machine."""
        entry = self.installed
        if entry is None or entry.key != key or not wire.intact(data, entry.request_format):
            return None
        if self.table.get(key) is self:
            del self.table[key]
        self.pending.append((data, entry))
        self.last_taken = max(self.last_taken, entry.seq)
        self.install_next()
        return entry

    def withdraw(self) -> None:
        """Nothing prepared any more (the exchange ended, or the machine moved elsewhere)."""
        entry, self.installed = self.installed, None
        if entry is not None and self.table.get(entry.key) is self:
            del self.table[entry.key]
        self.chain.clear()
        self._source = None
