"""The vehicle side of the MAVLink mission protocol, one store per vehicle for all mission types.

Follows https://mavlink.io/en/services/mission.html, with the two storage behaviours real
autopilots have:

- ``"atomic"`` (PX4): the uploaded items go to a scratch list; the stored plan is replaced only
  when the last item has arrived. A failed or abandoned upload leaves the old plan untouched.
- ``"in-place"`` (ArduPilot): MISSION_COUNT truncates the stored plan to the new count and each
  item overwrites its slot as it arrives, so an interrupted upload leaves a mix of new items
  (``0..k-1``) and old ones.

The store is pure protocol logic: it is fed decoded messages with :meth:`MissionStore.handle`,
sends replies through a callback, and does its timeouts in :meth:`MissionStore.poll` on the time
it is given. The vehicle calls both from its loop; tests drive them on a virtual clock.

Why the vehicle re-requests: during an upload the *vehicle* drives the transfer (it requests
item after item), so a lost MISSION_REQUEST_INT or MISSION_ITEM_INT is recovered by the vehicle
asking again after ``request_timeout``; the ground side only has to resend MISSION_COUNT if the
first request never comes.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import ClassVar

from gcsplan.errors import ParameterError, check_option

from ..items import MissionItem, MissionType
from ..link.mav import mavlink
from ..stored import ardupilot_stored
from .items_check import check_item, item_from_message, item_to_message, plan_id

__all__ = ["STORAGE_BEHAVIOURS", "MissionStore", "StoreParams"]

STORAGE_BEHAVIOURS = ("atomic", "in-place")
_TYPES = (MissionType.MISSION, MissionType.FENCE, MissionType.RALLY)
_TYPE_NAMES = {0: "mission", 1: "fence", 2: "rally", 255: "all"}

R = mavlink  # MAV_MISSION_* result constants live on the dialect module


@dataclass(frozen=True)
class StoreParams:
    """How the vehicle's mission protocol behaves (defaults: PX4-like).

    Parameters
    ----------
    storage : str
        ``"atomic"`` or ``"in-place"`` (see the module docstring).
    max_items : int
        Most items per mission type; a larger MISSION_COUNT gets MAV_MISSION_NO_SPACE.
    request_timeout : float
        Seconds before the vehicle asks again for the item it waits for (mavlink.io
        recommends 0.25 s for items; ArduPilot uses 1 s).
    upload_timeout : float
        Seconds without any item from the uploader before the upload is abandoned
        (PX4 5 s, ArduPilot 8 s).
    out_of_sequence : str
        What an unexpected item seq gets: ``"ignore"`` (drop it and re-request the expected
        one, as mavlink.io and PX4 do) or ``"nack"`` (MISSION_ACK MAV_MISSION_INVALID_SEQUENCE,
        the upload goes on, as ArduPilot does).
    cancel_ack_on_timeout : bool
        Send MISSION_ACK MAV_MISSION_OPERATION_CANCELLED when an upload is abandoned
        (ArduPilot); otherwise only a STATUSTEXT (PX4).
    restart_on_count : bool
        A new MISSION_COUNT from the uploader restarts its upload (ArduPilot). If False (PX4),
        a repeated MISSION_COUNT before any item re-sends the first request, and one after
        items have arrived gets MAV_MISSION_ERROR.
    legacy_requests : bool
        Request items with the deprecated MISSION_REQUEST instead of MISSION_REQUEST_INT.
    legacy_reply : str
        What answers a legacy MISSION_REQUEST: ``"int"`` (MISSION_ITEM_INT, as mavlink.io says)
        or ``"float"`` (MISSION_ITEM, as PX4 and ArduPilot do).
    clear_while_active : bool
        Whether MISSION_CLEAR_ALL is accepted while the mission runs (ArduPilot: no).
    param_storage : str
        ``"exact"`` (every field kept as received, like PX4) or ``"ardupilot"`` (mission items
        kept as ArduCopter's storage keeps them: :func:`mission_export.stored.ardupilot_stored`).
    """

    storage: str = "atomic"
    max_items: int = 1000
    request_timeout: float = 0.25
    upload_timeout: float = 5.0
    out_of_sequence: str = "ignore"
    cancel_ack_on_timeout: bool = False
    restart_on_count: bool = False
    legacy_requests: bool = False
    legacy_reply: str = "int"
    clear_while_active: bool = True
    param_storage: str = "exact"

    def __post_init__(self) -> None:
        check_option("storage", self.storage, STORAGE_BEHAVIOURS)
        check_option("param_storage", self.param_storage, ("exact", "ardupilot"))
        check_option("out_of_sequence", self.out_of_sequence, ("ignore", "nack"))
        check_option("legacy_reply", self.legacy_reply, ("int", "float"))
        if not isinstance(self.max_items, int) or not 0 < self.max_items <= 65535:
            raise ParameterError(f"max_items: expected 1..65535, got {self.max_items!r}")
        for name in ("request_timeout", "upload_timeout"):
            if not getattr(self, name) > 0:
                raise ParameterError(f"{name}: expected seconds > 0, got {getattr(self, name)!r}")


@dataclass
class _Upload:
    mission_type: int
    count: int
    partner: tuple[int, int]
    started: float
    last_rx: float
    last_request: float
    expected: int = 0
    items: list[MissionItem] = field(default_factory=list)
    legacy: bool = False


@dataclass
class _Nack:
    result: int
    mission_type: int
    at_seq: int | None
    times: int


class MissionStore:
    """Mission, fence and rally lists of one vehicle, and the protocol that fills them.

    Parameters
    ----------
    params : StoreParams
        Protocol behaviour.
    send : callable
        Takes one pymavlink message object to send to the link.
    log : logging.Logger
        Where protocol events go (the vehicle's per-sysid logger).
    current_seq : callable or None
        Returns the executor's current mission item (flagged ``current=1`` on download).
    mission_active : callable or None
        Returns whether the mission is running (for ``clear_while_active``).
    on_change : callable or None
        Called with the mission type whenever a stored list changes.
    """

    def __init__(
        self,
        params: StoreParams,
        send: Callable[[object], None],
        log: logging.Logger,
        current_seq: Callable[[], int] | None = None,
        mission_active: Callable[[], bool] | None = None,
        on_change: Callable[[int], None] | None = None,
    ) -> None:
        self.params = params
        self._send = send
        self.log = log
        self._current_seq = current_seq or (lambda: 0)
        self._mission_active = mission_active or (lambda: False)
        self._on_change = on_change or (lambda _t: None)
        self._lists: dict[int, tuple[MissionItem, ...]] = {int(t): () for t in _TYPES}
        self.upload: _Upload | None = None
        self._finished: tuple[tuple[int, int], int, int] | None = None  # partner, type, count
        self._nacks: list[_Nack] = []

    # ----------------------------------------------------------------- public API
    def items(self, mission_type: int = MissionType.MISSION) -> tuple[MissionItem, ...]:
        """The stored items of one type, in order."""
        return self._lists[int(mission_type)]

    def plan_id(self, mission_type: int = MissionType.MISSION) -> int:
        """A CRC32 of the stored items of one type (0 when empty)."""
        return plan_id(self._lists[int(mission_type)])

    def load(self, items: list[MissionItem], mission_type: int = MissionType.MISSION) -> None:
        """Replace one list directly (for tests and for starting with a mission on board)."""
        self._lists[int(mission_type)] = tuple(
            replace(it, seq=i, mission_type=int(mission_type)) for i, it in enumerate(items)
        )
        self._on_change(int(mission_type))

    def force_nack(
        self,
        result: int,
        *,
        mission_type: int = MissionType.MISSION,
        at_seq: int | None = None,
        times: int = 1,
    ) -> None:
        """Test hook: answer the next upload(s) with the MAV_MISSION_RESULT ``result``.

        With ``at_seq`` None the MISSION_COUNT is refused; otherwise the upload runs until item
        ``at_seq`` arrives and is refused there (an in-place store keeps items before it).
        """
        if not 0 < int(result) < 256:
            raise ParameterError(
                f"force_nack: result must be a MAV_MISSION_RESULT error, got {result}"
            )
        self._nacks.append(_Nack(int(result), int(mission_type), at_seq, int(times)))

    def handle(self, msg: object, now: float) -> bool:
        """Process one decoded message; return True if it belonged to the mission protocol."""
        handler = self._dispatch.get(msg.get_type())  # type: ignore[attr-defined]
        if handler is None:
            return False
        handler(self, msg, now)
        return True

    def poll(self, now: float) -> None:
        """Run the upload timers: re-request the expected item, or abandon a silent upload."""
        up = self.upload
        if up is None:
            return
        if now - up.last_rx > self.params.upload_timeout:
            self.log.warning(
                "upload of %s abandoned: no item for %.1f s (got %d of %d)",
                _TYPE_NAMES[up.mission_type],
                now - up.last_rx,
                up.expected,
                up.count,
            )
            if self.params.cancel_ack_on_timeout:
                self._ack(up.partner, up.mission_type, R.MAV_MISSION_OPERATION_CANCELLED)
            self._statustext(R.MAV_SEVERITY_CRITICAL, "Operation timeout")
            self.upload = None
        elif now - up.last_request >= self.params.request_timeout:
            self.log.debug("re-request %s item %d", _TYPE_NAMES[up.mission_type], up.expected)
            self._request(up, now)

    def next_deadline(self) -> float | None:
        """The time :meth:`poll` next has something to do, or None."""
        up = self.upload
        if up is None:
            return None
        return min(
            up.last_request + self.params.request_timeout, up.last_rx + self.params.upload_timeout
        )

    # ----------------------------------------------------------------- upload
    def _on_count(self, msg: object, now: float) -> None:
        partner = _source(msg)
        mtype = int(getattr(msg, "mission_type", 0))
        count = int(msg.count)  # type: ignore[attr-defined]
        self.log.info(
            "MISSION_COUNT %d (%s) from %d/%d", count, _TYPE_NAMES.get(mtype, mtype), *partner
        )
        up = self.upload
        if up is not None:
            if partner != up.partner:
                self.log.warning(
                    "MISSION_COUNT from %d/%d refused: upload by %d/%d in progress",
                    *partner,
                    *up.partner,
                )
                self._ack(partner, mtype, R.MAV_MISSION_DENIED)
                return
            if not self.params.restart_on_count:
                if up.expected == 0 and up.count == count and up.mission_type == mtype:
                    # Our first request was lost: ask again.
                    up.last_rx = now
                    self._request(up, now)
                else:
                    self.log.warning(
                        "MISSION_COUNT refused: already receiving item %d", up.expected
                    )
                    self._ack(partner, mtype, R.MAV_MISSION_ERROR)
                return
            self.log.info("upload restarted by its uploader")
            self.upload = None
        if mtype not in self._lists:
            self._ack(partner, mtype, R.MAV_MISSION_UNSUPPORTED)
            return
        nack = self._take_nack(mtype, None)
        if nack is not None:
            self.log.info("forced NACK %s at MISSION_COUNT", _result_name(nack))
            self._ack(partner, mtype, nack)
            return
        if count > self.params.max_items:
            self.log.warning(
                "MISSION_COUNT %d refused: at most %d items", count, self.params.max_items
            )
            self._ack(partner, mtype, R.MAV_MISSION_NO_SPACE)
            return
        self._finished = None
        if count == 0:  # the same as MISSION_CLEAR_ALL for this type
            self._set_list(mtype, [])
            self.log.info("empty %s uploaded: cleared", _TYPE_NAMES[mtype])
            self._ack(partner, mtype, R.MAV_MISSION_ACCEPTED)
            return
        if self.params.storage == "in-place":
            old = self._lists[mtype]
            if len(old) > count:
                self._set_list(mtype, list(old[:count]))
        self.upload = _Upload(mtype, count, partner, now, now, now)
        self._request(self.upload, now)

    def _on_item(self, msg: object, now: float) -> None:
        legacy = msg.get_type() == "MISSION_ITEM"  # type: ignore[attr-defined]
        partner = _source(msg)
        seq = int(msg.seq)  # type: ignore[attr-defined]
        mtype = int(getattr(msg, "mission_type", 0))
        up = self.upload
        if up is None:
            done = self._finished
            if done is not None and done[0] == partner and done[1] == mtype and seq == done[2] - 1:
                # The ground side lost our final ACK and sent the last item again.
                self.log.info("last %s item again: MISSION_ACK repeated", _TYPE_NAMES[mtype])
                self._ack(partner, mtype, R.MAV_MISSION_ACCEPTED)
            else:
                self.log.warning("item %d from %d/%d ignored: no upload in progress", seq, *partner)
                self._ack(partner, mtype, R.MAV_MISSION_ERROR)
            return
        if partner != up.partner:
            self._ack(partner, mtype, R.MAV_MISSION_DENIED)
            return
        if mtype != up.mission_type:
            self.log.warning(
                "item %d has mission_type %d during a %s upload",
                seq,
                mtype,
                _TYPE_NAMES[up.mission_type],
            )
            self._fail(R.MAV_MISSION_ERROR)
            return
        if seq >= up.count:
            self.log.warning("item %d is beyond the announced count %d", seq, up.count)
            self._fail(R.MAV_MISSION_INVALID_SEQUENCE)
            return
        if seq != up.expected:
            up.last_rx = now
            if self.params.out_of_sequence == "nack":
                self.log.info("item %d out of sequence (want %d): NACK", seq, up.expected)
                self._ack(partner, mtype, R.MAV_MISSION_INVALID_SEQUENCE)
            else:
                self.log.debug("item %d out of sequence (want %d): dropped", seq, up.expected)
                if seq > up.expected:
                    self._request(up, now)
            return
        up.legacy = up.legacy or legacy
        item = item_from_message(msg)
        nack = self._take_nack(mtype, seq)
        result, reason = (nack, "forced") if nack is not None else check_item(item, mtype)
        if result != R.MAV_MISSION_ACCEPTED:
            self.log.warning("item %d refused: %s (%s)", seq, _result_name(result), reason)
            self._fail(result)
            return
        up.last_rx = now
        up.expected += 1
        if self.params.param_storage == "ardupilot" and mtype == MissionType.MISSION:
            item = ardupilot_stored(item)
        if self.params.storage == "in-place":
            lst = list(self._lists[mtype])
            if seq < len(lst):
                lst[seq] = item
            else:
                lst.append(item)
            self._set_list(mtype, lst)
        else:
            up.items.append(item)
        if up.expected < up.count:
            self._request(up, now)
            return
        if self.params.storage == "atomic":
            self._set_list(mtype, up.items)
        self.upload = None
        self._finished = (partner, mtype, up.count)
        self.log.info(
            "upload of %d %s items accepted (id %08x, %.2f s)",
            up.count,
            _TYPE_NAMES[mtype],
            self.plan_id(mtype),
            now - up.started,
        )
        self._ack(partner, mtype, R.MAV_MISSION_ACCEPTED)

    def _fail(self, result: int) -> None:
        up = self.upload
        assert up is not None
        self._ack(up.partner, up.mission_type, result)
        self.upload = None
        if self.params.storage == "atomic":
            self.log.info("upload failed: previous %s kept", _TYPE_NAMES[up.mission_type])
        else:
            self.log.info(
                "upload failed after %d items: %s is a mix of new and old",
                up.expected,
                _TYPE_NAMES[up.mission_type],
            )

    def _request(self, up: _Upload, now: float) -> None:
        cls = (
            R.MAVLink_mission_request_message
            if self.params.legacy_requests
            else R.MAVLink_mission_request_int_message
        )
        self._send(cls(up.partner[0], up.partner[1], up.expected, up.mission_type))
        up.last_request = now

    # ----------------------------------------------------------------- download, clear, ack
    def _on_request_list(self, msg: object, now: float) -> None:
        partner = _source(msg)
        mtype = int(getattr(msg, "mission_type", 0))
        if mtype not in self._lists:
            self._ack(partner, mtype, R.MAV_MISSION_UNSUPPORTED)
            return
        if self.upload is not None:
            self.log.warning("download refused: upload in progress")
            self._ack(partner, mtype, R.MAV_MISSION_DENIED)
            return
        count = len(self._lists[mtype])
        self.log.info(
            "MISSION_REQUEST_LIST (%s) from %d/%d: %d items", _TYPE_NAMES[mtype], *partner, count
        )
        self._send(R.MAVLink_mission_count_message(partner[0], partner[1], count, mtype))

    def _on_request(self, msg: object, now: float) -> None:
        partner = _source(msg)
        legacy = msg.get_type() == "MISSION_REQUEST"  # type: ignore[attr-defined]
        mtype = int(getattr(msg, "mission_type", 0))
        seq = int(msg.seq)  # type: ignore[attr-defined]
        if mtype not in self._lists:
            self._ack(partner, mtype, R.MAV_MISSION_UNSUPPORTED)
            return
        if self.upload is not None:
            self._ack(partner, mtype, R.MAV_MISSION_DENIED)
            return
        lst = self._lists[mtype]
        if not 0 <= seq < len(lst):
            self.log.warning(
                "request for %s item %d of %d refused", _TYPE_NAMES[mtype], seq, len(lst)
            )
            self._ack(partner, mtype, R.MAV_MISSION_INVALID_SEQUENCE)
            return
        item = lst[seq]
        current = int(mtype == MissionType.MISSION and seq == self._current_seq())
        as_float = legacy and self.params.legacy_reply == "float"
        self._send(item_to_message(replace(item, current=current), partner, as_float))

    def _on_clear(self, msg: object, now: float) -> None:
        partner = _source(msg)
        mtype = int(getattr(msg, "mission_type", 0))
        types = list(self._lists) if mtype == MissionType.ALL else [mtype]
        if any(t not in self._lists for t in types):
            self._ack(partner, mtype, R.MAV_MISSION_UNSUPPORTED)
            return
        if self.upload is not None:
            self._ack(partner, mtype, R.MAV_MISSION_DENIED)
            return
        if (
            MissionType.MISSION in types
            and not self.params.clear_while_active
            and self._mission_active()
        ):
            self.log.warning("MISSION_CLEAR_ALL refused: mission running")
            self._ack(partner, mtype, R.MAV_MISSION_DENIED)
            return
        for t in types:
            self._set_list(t, [])
        self._finished = None
        self.log.info("MISSION_CLEAR_ALL (%s) from %d/%d", _TYPE_NAMES.get(mtype, mtype), *partner)
        self._ack(partner, mtype, R.MAV_MISSION_ACCEPTED)

    def _on_ack(self, msg: object, now: float) -> None:
        up = self.upload
        result = int(msg.type)  # type: ignore[attr-defined]
        if up is not None and _source(msg) == up.partner and result != R.MAV_MISSION_ACCEPTED:
            # The uploader cancels (mavlink.io "Canceling Operations").
            self.log.info("upload cancelled by the uploader (%s)", _result_name(result))
            self.upload = None

    _dispatch: ClassVar[dict[str, Callable[[MissionStore, object, float], None]]] = {
        "MISSION_COUNT": _on_count,
        "MISSION_ITEM_INT": _on_item,
        "MISSION_ITEM": _on_item,
        "MISSION_REQUEST_LIST": _on_request_list,
        "MISSION_REQUEST_INT": _on_request,
        "MISSION_REQUEST": _on_request,
        "MISSION_CLEAR_ALL": _on_clear,
        "MISSION_ACK": _on_ack,
    }

    # ----------------------------------------------------------------- helpers
    def _set_list(self, mtype: int, items: list[MissionItem]) -> None:
        self._lists[mtype] = tuple(items)
        self._on_change(mtype)

    def _ack(self, partner: tuple[int, int], mtype: int, result: int) -> None:
        if result != R.MAV_MISSION_ACCEPTED:
            self.log.info(
                "MISSION_ACK %s (%s) to %d/%d",
                _result_name(result),
                _TYPE_NAMES.get(mtype, mtype),
                *partner,
            )
        self._send(
            R.MAVLink_mission_ack_message(
                partner[0], partner[1], result, mtype if mtype < 256 else 0
            )
        )

    def _statustext(self, severity: int, text: str) -> None:
        self._send(R.MAVLink_statustext_message(severity, text.encode()[:50], 0, 0))

    def _take_nack(self, mtype: int, seq: int | None) -> int | None:
        for nack in self._nacks:
            if nack.mission_type == mtype and nack.at_seq == seq:
                nack.times -= 1
                if nack.times <= 0:
                    self._nacks.remove(nack)
                return nack.result
        return None


def _source(msg: object) -> tuple[int, int]:
    return (int(msg.get_srcSystem()), int(msg.get_srcComponent()))  # type: ignore[attr-defined]


def _result_name(result: int) -> str:
    entry = mavlink.enums["MAV_MISSION_RESULT"].get(int(result))
    return entry.name if entry is not None else str(result)
