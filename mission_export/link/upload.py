"""Client side of a mission upload (mavlink.io mission protocol), as an event-driven state machine.

    GCS  MISSION_COUNT(n) ─▶ vehicle
    GCS ◀─ MISSION_REQUEST_INT(seq)      (the vehicle asks for each item, in order)
    GCS  MISSION_ITEM_INT(seq) ─▶ vehicle
    ...
    GCS ◀─ MISSION_ACK(ACCEPTED or an error)

The machine does no I/O and reads no clock: :func:`mission_export.link.transfer.run_exchange`
feeds it messages and timeouts and sends what it returns, so the same code runs over UDP and
over an in-memory fake vehicle on a virtual clock.

Why it behaves as it does:

- MISSION_COUNT may be lost, so it is resent on timeout until the first request arrives.
- Item requests are the vehicle's to repeat: it knows which item it is missing. We answer every
  request, a re-request included, and ahead of time we send nothing.
- A request for an earlier item is answered too (it may be a stale duplicate, or the vehicle
  restarting from an item it lost). A request beyond the next item is impossible in this
  exchange (the vehicle cannot hold item k-1 before we sent it): it is a stale request of an
  earlier attempt and is ignored. A request beyond the item count cancels the upload.
- A legacy MISSION_REQUEST is answered with MISSION_ITEM_INT, as mavlink.io asks: the float
  MISSION_ITEM would round latitude and longitude to about a metre.
- When nothing comes for a timeout while items are being requested, we resend the highest item
  requested so far: a vehicle still waiting for it takes it, and one that already finished (PX4)
  answers a repeated last item with its ACK again, which recovers a lost final ACK.
- The final ACK may be lost for good (a vehicle need not repeat it). Once every item was requested
  and sent, running out of retries is not an error: the outcome is "ACK not heard" and the
  verification download decides whether the vehicle holds the mission.
- NACKs (MISSION_ACK with an error) are errors (mavlink.io), but on a lossy link a NACK may also
  be a late answer to something of an earlier exchange (a vehicle answers a stray item with
  ERROR), and not every vehicle ends an upload on one: ArduPilot sends INVALID_SEQUENCE for an
  out-of-order item and goes on, PX4 answers a late duplicate MISSION_COUNT with ERROR while it
  keeps receiving. So: a NACK of MISSION_COUNT is checked by sending MISSION_COUNT once more at
  once (a refusing vehicle refuses again, at once: two NACKs are final); INVALID_SEQUENCE during
  the item phase is ignored; any other NACK there stands unless the vehicle requests another item
  within one timeout. OPERATION_CANCELLED during the item phase is final at once.
- An ACCEPTED ACK before all items were sent is a stale ACK of an earlier exchange and is ignored.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

from ..items import MissionItem
from .mav import mavlink
from .results import (
    MavMissionResult,
    TransferProtocolError,
    TransferTimeout,
    mission_result_error,
    mission_type_name,
)

__all__ = ["UploadMachine", "item_message"]

ProgressCallback = Callable[[int, int], None]


def item_message(item: MissionItem, target_system: int, target_component: int) -> Any:
    """The MISSION_ITEM_INT message of one item."""
    return mavlink.MAVLink_mission_item_int_message(
        target_system,
        target_component,
        item.seq,
        item.frame,
        item.command,
        item.current,
        item.autocontinue,
        item.param1,
        item.param2,
        item.param3,
        item.param4,
        item.x,
        item.y,
        item.z,
        item.mission_type,
    )


class UploadMachine:
    """Upload ``items`` of one mission type to one vehicle.

    Parameters
    ----------
    items : sequence of MissionItem
        Items with ``seq`` = 0..n-1 and ``mission_type`` = ``mission_type``.
    mission_type : int
        MAV_MISSION_TYPE: 0 mission, 1 fence, 2 rally.
    target : (int, int)
        Vehicle system and component id.
    vehicle : str
        Name of the vehicle in errors.
    timeout : float
        Seconds to wait for a request or the ACK before resending.
    retries : int
        Resends of one message before giving up.
    ack_retries : int, optional
        Resends of the last item while waiting for the final ACK (default ``retries``); then the
        upload ends with :attr:`acked` False and the verification download decides.
    progress : callable, optional
        ``progress(items_requested, count)`` when a new item is first requested.

    Attributes
    ----------
    acked : bool
        The vehicle's ACCEPTED was heard.
    done : bool
        The exchange is over (see :attr:`error`).
    error : Exception or None
        Why it failed, if it did.
    """

    def __init__(
        self,
        items: Sequence[MissionItem],
        mission_type: int,
        target: tuple[int, int],
        vehicle: str,
        timeout: float,
        retries: int,
        ack_retries: int | None = None,
        progress: ProgressCallback | None = None,
    ) -> None:
        for i, it in enumerate(items):
            if it.seq != i:
                raise ValueError(f"{vehicle}: item {i} has seq {it.seq}; renumber the items first")
            if it.mission_type != mission_type:
                raise ValueError(
                    f"{vehicle}: item {i} has mission_type {it.mission_type}, "
                    f"uploading mission_type {mission_type}"
                )
        self.items = list(items)
        self.mission_type = int(mission_type)
        self.target = target
        self.vehicle = vehicle
        self.operation = f"{mission_type_name(mission_type)} upload"
        self.timeout = float(timeout)
        self.retries = int(retries)
        self.ack_retries = self.retries if ack_retries is None else int(ack_retries)
        self.progress = progress
        self.deadline = 0.0
        self.done = False
        self.acked = False
        self.error: Exception | None = None
        self.resent_items = 0
        self.ignored = 0
        self._nack: int | None = None  # a NACK that stands unless the vehicle goes on
        self._highest = -1  # highest seq requested so far
        self._attempts = 0  # sends of the message we are waiting an answer to
        self._messages: dict[int, Any] = {}

    # -- messages -----------------------------------------------------------------------------

    def _count(self) -> Any:
        return mavlink.MAVLink_mission_count_message(
            *self.target, len(self.items), self.mission_type
        )

    def _item(self, seq: int) -> Any:
        # Made once per item: a re-requested item is packed from the same message.
        msg = self._messages.get(seq)
        if msg is None:
            msg = self._messages[seq] = item_message(self.items[seq], *self.target)
        return msg

    @property
    def next_seq(self) -> int | None:
        """The item the vehicle should request next (the one after the highest requested so
        far), or None when the exchange is over or every item was requested."""
        seq = self._highest + 1
        return None if self.done or seq >= len(self.items) else seq

    def on_answered(self, first: int, last: int, now: float) -> list[Any]:
        """Requests for items ``first..last`` arrived in this order, one each, and the link
        answered each with its item, as :meth:`on_message` would have (:mod:`.item_loop`):
        take them into account at once. Returns the messages to send (none).

        Only the in-order case is taken this way (``first`` is :attr:`next_seq`), because
        then each request is the one for the item after the highest requested, which is
        always answered with that item and clears a NACK held for a timeout.
        """
        if self.done or first != self._highest + 1 or not first <= last < len(self.items):
            raise ValueError(
                f"{self.vehicle}: answered items {first}..{last} do not follow item "
                f"{self._highest} of {len(self.items)}"
            )
        self._nack = None
        self._highest = last
        if self.progress is not None:
            self.progress(last + 1, len(self.items))
        self._attempts = 1
        self.deadline = now + self.timeout
        return []

    def _cancel(self, result: int) -> Any:
        return mavlink.MAVLink_mission_ack_message(*self.target, result, self.mission_type)

    def _fail(self, error: Exception, out: list[Any] | None = None) -> list[Any]:
        self.error = error
        self.done = True
        return out or []

    # -- events -------------------------------------------------------------------------------

    def start(self, now: float) -> list[Any]:
        """Begin: send MISSION_COUNT."""
        self._attempts = 1
        self.deadline = now + self.timeout
        return [self._count()]

    def on_message(self, msg: Any, now: float) -> list[Any]:
        """Handle one message from the vehicle; return the messages to send."""
        if self.done:
            return []
        kind = msg.get_type()
        if getattr(msg, "mission_type", 0) != self.mission_type:
            return []  # another mission type's exchange (a stale answer)
        if kind in ("MISSION_REQUEST_INT", "MISSION_REQUEST"):
            return self._on_request(int(msg.seq), now)
        if kind == "MISSION_ACK":
            return self._on_ack(int(msg.type), now)
        return []

    def _on_request(self, seq: int, now: float) -> list[Any]:
        n = len(self.items)
        if seq >= n:
            what = f"vehicle requested item {seq} of a {n}-item upload"
            return self._fail(
                TransferProtocolError(self.vehicle, self.operation, what),
                [self._cancel(MavMissionResult.INVALID_SEQUENCE)],
            )
        if seq > self._highest + 1:
            # Impossible from this exchange (the vehicle cannot hold item seq-1 yet): a stale
            # request of an earlier attempt. Ignored; if the vehicle really skipped, the
            # timeout reports the item it never asked for.
            self.ignored += 1
            return []
        if seq >= self._highest:
            self._nack = None  # the vehicle goes on: an earlier NACK was not final
        if seq > self._highest:
            self._highest = seq
            if self.progress is not None:
                self.progress(seq + 1, n)
        self._attempts = 1
        self.deadline = now + self.timeout
        return [self._item(seq)]

    def _on_ack(self, result: int, now: float) -> list[Any]:
        n = len(self.items)
        if result == MavMissionResult.ACCEPTED:
            if self._highest != n - 1:
                return []  # stale ACK of an earlier exchange
            self.acked = True
            self.done = True
            return []
        if self._highest < 0:
            # An answer to MISSION_COUNT. A refusal is said again when asked again; a stale NACK
            # of an earlier exchange is followed by the real answer. So ask once more at once.
            if self._nack is not None:
                return self._fail(mission_result_error(self.vehicle, self.operation, result))
            self._nack = result
            self._attempts += 1
            self.deadline = now + self.timeout
            return [self._count()]
        if result == MavMissionResult.INVALID_SEQUENCE:
            return []  # out of sequence is recoverable; the vehicle re-requests what it wants
        if result == MavMissionResult.OPERATION_CANCELLED:
            return self._fail(mission_result_error(self.vehicle, self.operation, result))
        if self._nack is None:
            # Held for one timeout: final unless the vehicle goes on requesting.
            self._nack = result
            self.deadline = now + self.timeout
        return []

    def on_timeout(self, now: float) -> list[Any]:
        """Nothing came for ``timeout`` seconds: resend, or give up."""
        if self.done:
            return []
        n = len(self.items)
        if self._nack is not None:
            return self._fail(mission_result_error(self.vehicle, self.operation, self._nack))
        final = n > 0 and self._highest == n - 1
        if self._attempts > (self.ack_retries if final else self.retries):
            if final:
                # Every item was requested and sent: the ACK is lost or the vehicle silent.
                # The verification download decides; this is not a failure by itself.
                self.done = True
                return []
            waiting = (
                "MISSION_REQUEST_INT for item 0 (answer to MISSION_COUNT)"
                if self._highest < 0
                else f"MISSION_REQUEST_INT for item {self._highest + 1}"
            )
            if n == 0:
                waiting = "MISSION_ACK (answer to MISSION_COUNT 0)"
            return self._fail(
                TransferTimeout(self.vehicle, self.operation, waiting, self._attempts)
            )
        self._attempts += 1
        self.deadline = now + self.timeout
        if self._highest < 0:
            return [self._count()]
        # The vehicle waits for the highest item it asked for (an earlier request was stale or
        # is being repeated by the vehicle itself), so that is the one worth repeating.
        self.resent_items += 1
        return [self._item(self._highest)]
