"""Client side of a mission download (mavlink.io mission protocol) as an event-driven state machine.

    GCS  MISSION_REQUEST_LIST ─▶ vehicle
    GCS ◀─ MISSION_COUNT(n)
    GCS  MISSION_REQUEST_INT(0) ─▶ vehicle
    GCS ◀─ MISSION_ITEM_INT(0)
    ...
    GCS  MISSION_ACK(ACCEPTED) ─▶ vehicle

Here the ground station drives the requests, so it resends them: MISSION_REQUEST_LIST on the
default timeout, MISSION_REQUEST_INT on the (shorter) item timeout. An item with another ``seq``
than the one expected is a duplicate or a late answer to an earlier request: it is dropped and
not re-requested at once (answering every stale item with a request would keep a doubled stream
going for the rest of the transfer); the timeout re-requests the expected item. Like the upload
machine, this class does no I/O and reads no clock. NACKs get the same care as in an upload (a
NACK of MISSION_REQUEST_LIST is checked by asking once more; INVALID_SEQUENCE mid-transfer is
ignored; another NACK mid-transfer stands only if no further item comes).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from ..items import MissionItem
from .mav import mavlink
from .results import MavMissionResult, TransferTimeout, mission_result_error, mission_type_name

__all__ = ["DownloadMachine", "item_from_message"]


def item_from_message(msg: Any) -> MissionItem:
    """A MissionItem from a received MISSION_ITEM_INT."""
    return MissionItem(
        seq=int(msg.seq),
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
        mission_type=int(getattr(msg, "mission_type", 0)),
    )


class DownloadMachine:
    """Download the items of one mission type from one vehicle.

    Parameters
    ----------
    mission_type : int
        MAV_MISSION_TYPE: 0 mission, 1 fence, 2 rally.
    target : (int, int)
        Vehicle system and component id.
    vehicle : str
        Name of the vehicle in errors.
    timeout : float
        Seconds to wait for MISSION_COUNT before resending MISSION_REQUEST_LIST.
    item_timeout : float
        Seconds to wait for an item before requesting it again, until round trips have been
        measured; then the wait adapts (see :meth:`_rtt_sample`).
    retries : int
        Resends of one request before giving up.
    min_item_timeout : float
        Shortest adaptive wait for an item, seconds.
    progress : callable, optional
        ``progress(items_received, count)``.

    Attributes
    ----------
    items : list of MissionItem
        What was received, in order (complete once :attr:`done` without :attr:`error`).
    """

    def __init__(
        self,
        mission_type: int,
        target: tuple[int, int],
        vehicle: str,
        timeout: float,
        item_timeout: float,
        retries: int,
        progress: Callable[[int, int], None] | None = None,
        min_item_timeout: float = 0.02,
    ) -> None:
        self.mission_type = int(mission_type)
        self.target = target
        self.vehicle = vehicle
        self.operation = f"{mission_type_name(mission_type)} download"
        self.timeout = float(timeout)
        self.item_timeout = float(item_timeout)
        self.retries = int(retries)
        self.progress = progress
        self.items: list[MissionItem] = []
        self.count: int | None = None
        self.deadline = 0.0
        self.done = False
        self.error: Exception | None = None
        self.rerequests = 0
        self._attempts = 0
        self._nack: int | None = None
        self.min_item_timeout = float(min_item_timeout)
        self.rto = self.item_timeout  # current wait for an item
        self._srtt: float | None = None
        self._rttvar = 0.0
        self._sent_at: float | None = None  # first request of what we wait for (Karn: once only)

    def _request_list(self) -> Any:
        return mavlink.MAVLink_mission_request_list_message(*self.target, self.mission_type)

    def _request(self, seq: int) -> Any:
        return mavlink.MAVLink_mission_request_int_message(*self.target, seq, self.mission_type)

    def _ack(self) -> Any:
        return mavlink.MAVLink_mission_ack_message(
            *self.target, MavMissionResult.ACCEPTED, self.mission_type
        )

    def _rtt_sample(self, now: float) -> None:
        """Adapt the item wait to the link (RFC 6298's estimator; only answers to requests sent
        once are timed, Karn's rule). On a fast link a lost item is asked for again after a few
        round trips rather than a fixed 250 ms; on a slow one (a radio) the wait grows instead
        of requesting every item twice. Clamped to [min_item_timeout, timeout]."""
        if self._sent_at is None:
            return
        r = max(now - self._sent_at, 0.0)
        if self._srtt is None:
            self._srtt, self._rttvar = r, r / 2
        else:
            self._rttvar = 0.75 * self._rttvar + 0.25 * abs(self._srtt - r)
            self._srtt = 0.875 * self._srtt + 0.125 * r
        rto = self._srtt + max(4 * self._rttvar, self.min_item_timeout / 2)
        self.rto = min(max(rto, self.min_item_timeout), self.timeout)

    def start(self, now: float) -> list[Any]:
        """Begin: send MISSION_REQUEST_LIST."""
        self._sent_at = now
        self._attempts = 1
        self.deadline = now + self.timeout
        return [self._request_list()]

    def on_message(self, msg: Any, now: float) -> list[Any]:
        """Handle one message from the vehicle; return the messages to send."""
        if self.done or getattr(msg, "mission_type", 0) != self.mission_type:
            return []
        kind = msg.get_type()
        if kind == "MISSION_COUNT":
            if self.count is not None:
                return []  # answer to a resent MISSION_REQUEST_LIST
            self.count = int(msg.count)
            self._nack = None
            self._rtt_sample(now)
            if self.progress is not None:
                self.progress(0, self.count)
            if self.count == 0:
                self.done = True
                return [self._ack()]
            return self._next(now)
        if kind == "MISSION_ITEM_INT" and self.count is not None:
            if int(msg.seq) != len(self.items):
                return []  # duplicate or late: dropped, the timeout re-requests
            self.items.append(item_from_message(msg))
            self._nack = None
            self._rtt_sample(now)
            if self.progress is not None:
                self.progress(len(self.items), self.count)
            if len(self.items) == self.count:
                self.done = True
                return [self._ack()]
            return self._next(now)
        if kind == "MISSION_ACK":
            return self._on_ack(int(msg.type), now)
        return []

    def _on_ack(self, result: int, now: float) -> list[Any]:
        if result == MavMissionResult.ACCEPTED:
            return []  # stale ACK of an earlier exchange
        if self.count is None:
            # An answer to MISSION_REQUEST_LIST, or a late NACK of an earlier exchange: ask once
            # more at once; a vehicle that refuses says so again (two NACKs are final).
            if self._nack is not None:
                self.error = mission_result_error(self.vehicle, self.operation, result)
                self.done = True
                return []
            self._nack = result
            self._attempts += 1
            self.deadline = now + self.timeout
            return [self._request_list()]
        if result == MavMissionResult.OPERATION_CANCELLED:
            self.error = mission_result_error(self.vehicle, self.operation, result)
            self.done = True
        elif result != MavMissionResult.INVALID_SEQUENCE:
            # Mid-transfer a NACK stands only if no further item comes (raised when the
            # re-requests run out); a late one of an earlier exchange is forgotten on progress.
            self._nack = result
        return []

    def _next(self, now: float) -> list[Any]:
        self._attempts = 1
        self._sent_at = now
        self.deadline = now + self.rto
        return [self._request(len(self.items))]

    def on_timeout(self, now: float) -> list[Any]:
        """Nothing came in time: request again, or give up."""
        if self.done:
            return []
        if self._attempts > self.retries or (self._nack is not None and self.count is None):
            if self._nack is not None:
                self.error = mission_result_error(self.vehicle, self.operation, self._nack)
                self.done = True
                return []
            if self.count is None:
                waiting = "MISSION_COUNT (answer to MISSION_REQUEST_LIST)"
            else:
                waiting = f"MISSION_ITEM_INT for item {len(self.items)} of {self.count}"
            self.error = TransferTimeout(self.vehicle, self.operation, waiting, self._attempts)
            self.done = True
            return []
        self._attempts += 1
        self._sent_at = None
        if self.count is None:
            self.deadline = now + self.timeout
            return [self._request_list()]
        self.rerequests += 1
        # Back off: each repeat waits twice as long (up to ``timeout``), so a slow vehicle is not
        # flooded with requests for the same item.
        self.deadline = now + min(self.rto * 2 ** (self._attempts - 2), self.timeout)
        seq = len(self.items)
        if self._attempts > 2 and seq > 0:
            # Some vehicles (MAVSDK's MissionRawServer 4.1) rewind their expected sequence when a
            # late duplicate request for an earlier item arrives, and from then on ignore
            # requests beyond it. Asking for the previous item first lets such a vehicle catch
            # up; a vehicle that follows the protocol just sends one item we drop.
            return [self._request(seq - 1), self._request(seq)]
        return [self._request(seq)]
