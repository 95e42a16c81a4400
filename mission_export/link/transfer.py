"""Mission protocol client: upload, download, clear, set current, start; verified uploads.

The exchanges are state machines without I/O (:mod:`.upload`, :mod:`.download`, :mod:`.command`
and the two small ones here); :func:`run_exchange` drives one over a :class:`Link`, whose
``recv(timeout)`` measures time on the link's clock. :class:`MissionClient` is what callers use:

>>> client = MissionClient(link)                                          # doctest: +SKIP
>>> client.upload_verified(items)         # upload, read back, compare    # doctest: +SKIP

An upload is reported successful only when the items read back from the vehicle equal the items
sent (:func:`mission_export.link.verify.compare_items`). Any failure leaves the vehicle's mission
*unknown*: a PX4-style vehicle keeps the old mission until the last item arrives, but an
ArduPilot-style one replaces items as they come and may hold a mix of old and new.
"""

from __future__ import annotations

import time as _time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from enum import Enum
from typing import Any, Protocol

from gcsplan.errors import LinkError, ParameterError

from ..clock import Clock
from ..items import MissionItem, MissionType
from .command import CommandMachine
from .download import DownloadMachine
from .mav import mavlink
from .results import (
    MavMissionResult,
    MissionMismatch,
    MissionResultError,
    MissionUnsupported,
    TransferTimeout,
    mission_result_error,
    mission_type_name,
)
from .upload import UploadMachine
from .verify import ALT_TOLERANCE_M, ardupilot_stored, compare_items

__all__ = [
    "Link",
    "MissionClient",
    "MissionState",
    "TransferParams",
    "UploadFailed",
    "UploadResult",
    "VerifiedUpload",
    "run_exchange",
]

#: ``progress(phase, done, total)``, e.g. ``("mission upload", 12, 120)``.
Progress = Callable[[str, int, int], None]


@dataclass(frozen=True)
class TransferParams:
    """Timeouts and retries of the mission protocol client (mavlink.io recommendations).

    Parameters
    ----------
    timeout : float
        Seconds to wait for an answer before resending (MISSION_COUNT, MISSION_REQUEST_LIST,
        MISSION_CLEAR_ALL, commands) or, during an upload, for the vehicle's next request.
    item_timeout : float
        Seconds to wait for an item during a download before requesting it again, until the
        round trip has been measured; then the wait adapts to the link (a few round trips,
        between ``min_item_timeout`` and ``timeout``), doubling for each repeat.
    min_item_timeout : float
        Shortest adaptive wait for a download item, seconds.
    retries : int
        Resends of one message before the operation fails.
    ack_retries : int
        Resends of the last item when the final MISSION_ACK does not come; then the
        verification download decides (the ACK may simply be lost).
    attempts : int
        Whole upload-and-verify attempts when an attempt fails by timeout or mismatch
        (a refusal by the vehicle is not retried).
    verify_downloads : int
        Tries of the verification download that follows an upload before the attempt counts
        as failed (a download that times out says nothing about the upload).
    alt_tolerance : float
        Largest altitude difference accepted by the verification, metres.
    skip_home_item : bool
        Do not compare item 0 of a mission (ArduPilot keeps its home there).
    """

    timeout: float = 1.5
    item_timeout: float = 0.25
    min_item_timeout: float = 0.02
    retries: int = 5
    ack_retries: int = 2
    attempts: int = 2
    verify_downloads: int = 2
    alt_tolerance: float = ALT_TOLERANCE_M
    skip_home_item: bool = False

    def __post_init__(self) -> None:
        for name in ("timeout", "item_timeout", "min_item_timeout"):
            value = getattr(self, name)
            if not value > 0:
                raise ParameterError(f"TransferParams.{name} must be > 0 s, got {value!r}")
        for name in ("retries", "ack_retries"):
            if getattr(self, name) < 0:
                raise ParameterError(
                    f"TransferParams.{name} must be >= 0, got {getattr(self, name)!r}"
                )
        if self.verify_downloads < 1:
            raise ParameterError(
                f"TransferParams.verify_downloads must be >= 1, got {self.verify_downloads!r}"
            )
        if self.attempts < 1:
            raise ParameterError(f"TransferParams.attempts must be >= 1, got {self.attempts!r}")
        if not self.alt_tolerance >= 0:
            raise ParameterError(
                f"TransferParams.alt_tolerance must be >= 0 m, got {self.alt_tolerance!r}"
            )


class Link(Protocol):
    """What the client needs of a link to one vehicle (see connection.VehicleLink)."""

    name: str
    target_system: int
    target_component: int
    clock: Clock
    transfer_lock: Any

    def send(self, msg: Any) -> None:
        """Send one message to the vehicle."""
        ...

    def recv(self, timeout: float) -> Any | None:
        """The next message from the vehicle, or None after ``timeout`` clock seconds."""
        ...

    def drain(self) -> int:
        """Drop queued messages."""
        ...


class Exchange(Protocol):
    """An event-driven protocol state machine."""

    deadline: float
    done: bool
    error: Exception | None

    def start(self, now: float) -> list[Any]: ...
    def on_message(self, msg: Any, now: float) -> list[Any]: ...
    def on_timeout(self, now: float) -> list[Any]: ...


def run_exchange(machine: Exchange, link: Link) -> Exchange:
    """Drive ``machine`` over ``link`` until it is done; raise its error if it failed.

    A link with its own ``exchange(machine)`` (connection.VehicleLink: messages handled on the
    receive thread) runs it; any other link is polled with ``recv(timeout)``.
    """
    own = getattr(link, "exchange", None)
    if own is not None:
        return own(machine)
    clock = link.clock
    link.drain()  # nothing queued before our first request can answer it
    for out in machine.start(clock.monotonic()):
        link.send(out)
    while not machine.done:
        now = clock.monotonic()
        wait = machine.deadline - now
        if wait <= 0:
            replies = machine.on_timeout(now)
        else:
            msg = link.recv(wait)
            if msg is None:
                continue
            replies = machine.on_message(msg, clock.monotonic())
        for out in replies:
            link.send(out)
    if machine.error is not None:
        raise machine.error
    return machine


class _ClearMachine:
    """MISSION_CLEAR_ALL(type) → MISSION_ACK(type); resent on timeout."""

    def __init__(
        self, mission_type: int, target: tuple[int, int], vehicle: str, timeout: float, retries: int
    ):
        self.mission_type = mission_type
        self.target = target
        self.vehicle = vehicle
        self.operation = f"{mission_type_name(mission_type)} clear"
        self.timeout = timeout
        self.retries = retries
        self.deadline = 0.0
        self.done = False
        self.error: Exception | None = None
        self._attempts = 0

    def _send(self, now: float) -> list[Any]:
        self._attempts += 1
        self.deadline = now + self.timeout
        return [mavlink.MAVLink_mission_clear_all_message(*self.target, self.mission_type)]

    def start(self, now: float) -> list[Any]:
        return self._send(now)

    def on_message(self, msg: Any, now: float) -> list[Any]:
        if self.done or msg.get_type() != "MISSION_ACK":
            return []
        if (
            self.mission_type != MissionType.ALL
            and getattr(msg, "mission_type", 0) != self.mission_type
        ):
            return []
        self.done = True
        if int(msg.type) != MavMissionResult.ACCEPTED:
            self.error = mission_result_error(self.vehicle, self.operation, int(msg.type))
        return []

    def on_timeout(self, now: float) -> list[Any]:
        if self._attempts > self.retries:
            self.error = TransferTimeout(
                self.vehicle, self.operation, "MISSION_ACK", self._attempts
            )
            self.done = True
            return []
        return self._send(now)


class _SetCurrentMachine:
    """Make item ``seq`` current; done when MISSION_CURRENT reports it (or the command is ACKed).

    MAV_CMD_DO_SET_MISSION_CURRENT is the current way (answered by COMMAND_ACK);
    MISSION_SET_CURRENT the deprecated one that older vehicles and MAVSDK's MissionRawServer
    understand (answered only by the broadcast MISSION_CURRENT, or by a STATUSTEXT on failure).
    Both are idempotent for one ``seq``, so both go out together: whichever the vehicle knows
    works at once, without waiting out a timeout on the other.
    """

    def __init__(
        self, seq: int, target: tuple[int, int], vehicle: str, timeout: float, retries: int
    ):
        self.seq = seq
        self.target = target
        self.vehicle = vehicle
        self.operation = f"set current item {seq}"
        self.timeout = timeout
        self.retries = retries
        self.deadline = 0.0
        self.done = False
        self.error: Exception | None = None
        self._attempts = 0
        self._command_answered = False

    def _send(self, now: float) -> list[Any]:
        self._attempts += 1
        self.deadline = now + self.timeout
        cmd = mavlink.MAVLink_command_long_message(
            *self.target,
            mavlink.MAV_CMD_DO_SET_MISSION_CURRENT,
            self._attempts - 1,
            float(self.seq),
            0,
            0,
            0,
            0,
            0,
            0,
        )
        return [cmd, mavlink.MAVLink_mission_set_current_message(*self.target, self.seq)]

    def start(self, now: float) -> list[Any]:
        return self._send(now)

    def on_message(self, msg: Any, now: float) -> list[Any]:
        if self.done:
            return []
        kind = msg.get_type()
        if kind == "MISSION_CURRENT" and int(msg.seq) == self.seq:
            self.done = True
        elif kind == "COMMAND_ACK" and int(msg.command) == mavlink.MAV_CMD_DO_SET_MISSION_CURRENT:
            result = int(msg.result)
            if result == mavlink.MAV_RESULT_ACCEPTED:
                self.done = True
            elif result not in (mavlink.MAV_RESULT_IN_PROGRESS, mavlink.MAV_RESULT_UNSUPPORTED):
                self._command_answered = True
                self.done = True
                text = f"MAV_RESULT {result} (no such item, or not allowed now)"
                self.error = LinkError(f"{self.vehicle}: {self.operation} refused: {text}")
        elif (
            kind == "STATUSTEXT"
            and not self._command_answered
            and int(msg.severity) <= mavlink.MAV_SEVERITY_ERROR
        ):
            # How a vehicle that only knows MISSION_SET_CURRENT says no (mavlink.io).
            text = msg.text if isinstance(msg.text, str) else msg.text.decode(errors="replace")
            self.done = True
            self.error = LinkError(
                f"{self.vehicle}: {self.operation} refused: {text.strip(chr(0))}"
            )
        return []

    def on_timeout(self, now: float) -> list[Any]:
        if self._attempts > self.retries:
            self.error = TransferTimeout(
                self.vehicle, self.operation, f"MISSION_CURRENT with seq {self.seq}", self._attempts
            )
            self.done = True
            return []
        return self._send(now)


class MissionState(Enum):
    """What the ground station knows about a vehicle's mission after an operation."""

    VERIFIED = "verified"
    """Read back and identical to what was sent."""
    UNKNOWN = "unknown"
    """An upload failed: the vehicle may hold the old mission, part of the new one, or a mix."""
    UNTOUCHED = "untouched"
    """Nothing was sent (no heartbeat, or an earlier step failed): it holds what it held."""


@dataclass(frozen=True)
class UploadResult:
    """Outcome of one protocol upload (no verification)."""

    mission_type: int
    count: int
    acked: bool
    """The vehicle's MISSION_ACK(ACCEPTED) was heard (False: lost; verify decides)."""
    resent_items: int


@dataclass(frozen=True)
class VerifiedUpload:
    """A verified upload: the vehicle holds exactly ``count`` items as sent."""

    mission_type: int
    count: int
    attempts: int
    acked: bool
    seconds: float
    state: MissionState = MissionState.VERIFIED
    notes: tuple[str, ...] = field(default=())


class UploadFailed(LinkError):
    """An upload could not be verified; the vehicle's mission of that type is unknown."""

    state = MissionState.UNKNOWN

    def __init__(self, vehicle: str, mission_type: int, cause: LinkError, attempts: int) -> None:
        self.vehicle = vehicle
        self.mission_type = mission_type
        self.cause = cause
        self.attempts = attempts
        tries = f" (after {attempts} attempts)" if attempts > 1 else ""
        super().__init__(
            f"{cause}{tries}; the vehicle's {mission_type_name(mission_type)} is now UNKNOWN"
        )


#: Errors after which a whole upload attempt is repeated; refusals are final.
_RETRYABLE = (TransferTimeout, MissionMismatch)


class MissionClient:
    """Mission operations on one vehicle, one at a time (``link.transfer_lock``).

    Parameters
    ----------
    link : Link
        The vehicle (:meth:`mission_export.link.connection.MavConnection.vehicle`).
    params : TransferParams
        Timeouts, retries and verification tolerances.
    """

    def __init__(self, link: Link, params: TransferParams | None = None) -> None:
        self.link = link
        self.params = params or TransferParams()

    @property
    def _target(self) -> tuple[int, int]:
        return (self.link.target_system, self.link.target_component)

    # -- single exchanges ---------------------------------------------------------------------

    def _upload(
        self, items: Sequence[MissionItem], mission_type: int, progress: Progress | None
    ) -> UploadResult:
        p = self.params
        phase = f"{mission_type_name(mission_type)} upload"
        if not items:
            # An empty upload is a clear. MISSION_CLEAR_ALL first: MAVSDK's MissionRawServer
            # (4.1) is left unable to take the next upload after a MISSION_COUNT of 0. ArduPilot
            # refuses a clear while flying the mission but takes a count of 0, so that is the
            # fallback. Either way the verification download checks the result.
            clear = _ClearMachine(
                int(mission_type), self._target, self.link.name, p.timeout, p.retries
            )
            try:
                run_exchange(clear, self.link)
                return UploadResult(int(mission_type), 0, True, 0)
            except MissionResultError:
                pass
        machine = UploadMachine(
            items,
            mission_type,
            self._target,
            self.link.name,
            p.timeout,
            p.retries,
            ack_retries=p.ack_retries,
            progress=(lambda done, total: progress(phase, done, total)) if progress else None,
        )
        run_exchange(machine, self.link)
        return UploadResult(int(mission_type), len(items), machine.acked, machine.resent_items)

    def _download(
        self, mission_type: int, progress: Progress | None, phase: str
    ) -> list[MissionItem]:
        p = self.params
        machine = DownloadMachine(
            mission_type,
            self._target,
            self.link.name,
            p.timeout,
            p.item_timeout,
            p.retries,
            progress=(lambda done, total: progress(phase, done, total)) if progress else None,
            min_item_timeout=p.min_item_timeout,
        )
        run_exchange(machine, self.link)
        return machine.items

    def _verify_download(
        self, mission_type: int, progress: Progress | None, phase: str, notes: list[str]
    ) -> list[MissionItem]:
        for attempt in range(1, self.params.verify_downloads + 1):
            try:
                return self._download(mission_type, progress, phase)
            except TransferTimeout as exc:
                if attempt == self.params.verify_downloads:
                    raise
                notes.append(f"read-back {attempt}: {exc}")
        raise AssertionError("unreachable")

    def upload(
        self,
        items: Sequence[MissionItem],
        mission_type: int = MissionType.MISSION,
        progress: Progress | None = None,
    ) -> UploadResult:
        """Upload items by the protocol alone (no read-back); prefer :meth:`upload_verified`."""
        with self.link.transfer_lock:
            return self._upload(items, mission_type, progress)

    def download(
        self, mission_type: int = MissionType.MISSION, progress: Progress | None = None
    ) -> list[MissionItem]:
        """Read the vehicle's items of one mission type."""
        with self.link.transfer_lock:
            return self._download(
                mission_type, progress, f"{mission_type_name(mission_type)} download"
            )

    def clear(self, mission_type: int = MissionType.MISSION, verify: bool = True) -> None:
        """MISSION_CLEAR_ALL; with ``verify``, read back and require an empty list.

        Raises
        ------
        MissionMismatch
            The vehicle acknowledged the clear but still holds items.
        """
        p = self.params
        with self.link.transfer_lock:
            run_exchange(
                _ClearMachine(
                    int(mission_type), self._target, self.link.name, p.timeout, p.retries
                ),
                self.link,
            )
            if not verify:
                return
            types = [0, 1, 2] if mission_type == MissionType.ALL else [int(mission_type)]
            for t in types:
                try:
                    left = self._download(t, None, f"{mission_type_name(t)} download")
                except MissionUnsupported:
                    continue
                if left:
                    raise MissionMismatch(
                        self.link.name, t, f"still {len(left)} items after a clear"
                    )

    def set_current(self, seq: int) -> None:
        """Make item ``seq`` the current one (MISSION_CURRENT confirms)."""
        p = self.params
        with self.link.transfer_lock:
            run_exchange(
                _SetCurrentMachine(int(seq), self._target, self.link.name, p.timeout, p.retries),
                self.link,
            )

    def start(self, first: int = 0, last: int = 0) -> None:
        """MAV_CMD_MISSION_START (param1 first item, param2 last item); COMMAND_ACK checked."""
        p = self.params
        with self.link.transfer_lock:
            machine = CommandMachine(
                mavlink.MAV_CMD_MISSION_START,
                (float(first), float(last)),
                self._target,
                self.link.name,
                p.timeout,
                p.retries,
            )
            run_exchange(machine, self.link)

    # -- verified upload ----------------------------------------------------------------------

    def _storage(self) -> Callable[[MissionItem], MissionItem] | None:
        """The storage model of an ArduPilot vehicle (by its HEARTBEAT), else None."""
        vehicles = getattr(getattr(self.link, "connection", None), "vehicles", None) or {}
        info = vehicles.get(self.link.target_system)
        if info is not None and info.autopilot == mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA:
            return ardupilot_stored
        return None

    def _held_differs(
        self,
        items: Sequence[MissionItem],
        mission_type: int,
        progress: Progress | None,
        notes: list[str],
    ) -> str | None:
        """Read the vehicle's items back; the first difference from ``items``, or None."""
        p = self.params
        skip = p.skip_home_item and mission_type == MissionType.MISSION
        phase = f"{mission_type_name(mission_type)} verify"
        got = self._verify_download(mission_type, progress, phase, notes)
        return compare_items(items, got, p.alt_tolerance, skip_first=skip, stored=self._storage())

    def holds(
        self, items: Sequence[MissionItem], mission_type: int = MissionType.MISSION
    ) -> str | None:
        """Whether the vehicle holds ``items`` (compared as :meth:`upload_verified` does): the
        first difference, or None when it does."""
        with self.link.transfer_lock:
            return self._held_differs(items, mission_type, None, [])

    def upload_verified(
        self,
        items: Sequence[MissionItem],
        mission_type: int = MissionType.MISSION,
        progress: Progress | None = None,
    ) -> VerifiedUpload:
        """Upload, read back and compare; retry whole attempts after timeouts and mismatches.

        Raises
        ------
        UploadFailed
            With ``cause`` the last error (a :class:`MissionResultError` subclass for a refusal,
            :class:`TransferTimeout`, :class:`MissionMismatch`, ...). The vehicle's mission of
            this type is then UNKNOWN.
        """
        p = self.params
        t0 = _time.perf_counter()
        notes: list[str] = []
        name = mission_type_name(mission_type)
        with self.link.transfer_lock:
            for attempt in range(1, p.attempts + 1):
                try:
                    sent = self._upload(items, mission_type, progress)
                    if not sent.acked:
                        notes.append(
                            f"{name} ACK not heard (attempt {attempt}); verified by read-back"
                        )
                    diff = self._held_differs(items, mission_type, progress, notes)
                    if diff is not None:
                        raise MissionMismatch(self.link.name, mission_type, diff)
                    return VerifiedUpload(
                        int(mission_type),
                        len(items),
                        attempt,
                        sent.acked,
                        _time.perf_counter() - t0,
                        notes=tuple(notes),
                    )
                except MissionResultError as exc:
                    raise UploadFailed(self.link.name, mission_type, exc, attempt) from exc
                except _RETRYABLE as exc:
                    notes.append(f"attempt {attempt}: {exc}")
                    if attempt == p.attempts:
                        raise UploadFailed(self.link.name, mission_type, exc, attempt) from exc
                except LinkError as exc:
                    raise UploadFailed(self.link.name, mission_type, exc, attempt) from exc
        raise AssertionError("unreachable")
