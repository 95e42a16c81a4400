"""Typed errors of the MAVLink link layer: refusals, timeouts, protocol faults, mismatches.

Every error names the vehicle, the operation and what went wrong, in one line, so that the CLI
can print it as is. A vehicle refusal arrives as a MISSION_ACK whose ``type`` is a
MAV_MISSION_RESULT other than ACCEPTED (mavlink.io, mission protocol); :func:`mission_result_error`
turns it into the subclass of :class:`MissionResultError` for that code.
"""

from __future__ import annotations

from enum import IntEnum

from gcsplan.errors import LinkError

__all__ = [
    "CommandError",
    "HeartbeatTimeout",
    "MavMissionResult",
    "MissionCancelled",
    "MissionDenied",
    "MissionGenericError",
    "MissionInvalid",
    "MissionInvalidParam",
    "MissionInvalidSequence",
    "MissionMismatch",
    "MissionNoSpace",
    "MissionResultError",
    "MissionUnsupported",
    "MissionUnsupportedFrame",
    "TransferProtocolError",
    "TransferTimeout",
    "mission_result_error",
    "mission_type_name",
]


class MavMissionResult(IntEnum):
    """MAV_MISSION_RESULT (common.xml)."""

    ACCEPTED = 0
    ERROR = 1
    UNSUPPORTED_FRAME = 2
    UNSUPPORTED = 3
    NO_SPACE = 4
    INVALID = 5
    INVALID_PARAM1 = 6
    INVALID_PARAM2 = 7
    INVALID_PARAM3 = 8
    INVALID_PARAM4 = 9
    INVALID_PARAM5_X = 10
    INVALID_PARAM6_Y = 11
    INVALID_PARAM7 = 12
    INVALID_SEQUENCE = 13
    DENIED = 14
    OPERATION_CANCELLED = 15


#: Readable text per MAV_MISSION_RESULT (after the descriptions in common.xml).
RESULT_TEXT: dict[int, str] = {
    MavMissionResult.ACCEPTED: "accepted",
    MavMissionResult.ERROR: "generic error (the vehicle gave no reason)",
    MavMissionResult.UNSUPPORTED_FRAME: "a coordinate frame is not supported",
    MavMissionResult.UNSUPPORTED: "a command or this mission type is not supported",
    MavMissionResult.NO_SPACE: "the mission does not fit in the vehicle's storage",
    MavMissionResult.INVALID: "an item has an invalid parameter",
    MavMissionResult.INVALID_PARAM1: "param1 of an item is invalid",
    MavMissionResult.INVALID_PARAM2: "param2 of an item is invalid",
    MavMissionResult.INVALID_PARAM3: "param3 of an item is invalid",
    MavMissionResult.INVALID_PARAM4: "param4 of an item is invalid",
    MavMissionResult.INVALID_PARAM5_X: "x (param5, latitude) of an item is invalid",
    MavMissionResult.INVALID_PARAM6_Y: "y (param6, longitude) of an item is invalid",
    MavMissionResult.INVALID_PARAM7: "z (param7, altitude) of an item is invalid",
    MavMissionResult.INVALID_SEQUENCE: "an item arrived out of sequence",
    MavMissionResult.DENIED: "the vehicle denies mission changes now (armed, busy or locked)",
    MavMissionResult.OPERATION_CANCELLED: "the vehicle cancelled the operation",
}

_MISSION_TYPE_NAMES = {0: "mission", 1: "fence", 2: "rally", 255: "all"}


def mission_type_name(mission_type: int) -> str:
    """``"mission"``, ``"fence"``, ``"rally"`` or ``"all"`` for a MAV_MISSION_TYPE."""
    return _MISSION_TYPE_NAMES.get(int(mission_type), f"mission type {int(mission_type)}")


class MissionResultError(LinkError):
    """The vehicle answered a mission operation with a MAV_MISSION_RESULT other than ACCEPTED.

    Attributes
    ----------
    vehicle : str
        Who refused ("sysid 3 at udpout:127.0.0.1:14542").
    operation : str
        What was refused ("mission upload", "fence download", "mission clear").
    result : int
        The MAV_MISSION_RESULT code.
    """

    def __init__(self, vehicle: str, operation: str, result: int) -> None:
        self.vehicle = vehicle
        self.operation = operation
        self.result = int(result)
        try:
            name = MavMissionResult(self.result).name
        except ValueError:
            name = f"code {self.result}"
        text = RESULT_TEXT.get(self.result, "a result code this client does not know")
        super().__init__(f"{vehicle}: {operation} refused: MAV_MISSION_{name} ({text})")


class MissionGenericError(MissionResultError):
    """MAV_MISSION_ERROR: refusal without a reason."""


class MissionUnsupportedFrame(MissionResultError):
    """MAV_MISSION_UNSUPPORTED_FRAME."""


class MissionUnsupported(MissionResultError):
    """MAV_MISSION_UNSUPPORTED: a command, or the mission type itself, is not supported."""


class MissionNoSpace(MissionResultError):
    """MAV_MISSION_NO_SPACE: too many items."""


class MissionInvalid(MissionResultError):
    """MAV_MISSION_INVALID: an item is invalid (no parameter named)."""


class MissionInvalidParam(MissionInvalid):
    """MAV_MISSION_INVALID_PARAM1 .. INVALID_PARAM7; ``param`` is 1..7."""

    @property
    def param(self) -> int:
        """Which parameter (1..7) the vehicle rejected."""
        return self.result - MavMissionResult.INVALID_PARAM1 + 1


class MissionInvalidSequence(MissionResultError):
    """MAV_MISSION_INVALID_SEQUENCE."""


class MissionDenied(MissionResultError):
    """MAV_MISSION_DENIED: the vehicle will not take a mission now."""


class MissionCancelled(MissionResultError):
    """MAV_MISSION_OPERATION_CANCELLED."""


_RESULT_CLASS: dict[int, type[MissionResultError]] = {
    MavMissionResult.ERROR: MissionGenericError,
    MavMissionResult.UNSUPPORTED_FRAME: MissionUnsupportedFrame,
    MavMissionResult.UNSUPPORTED: MissionUnsupported,
    MavMissionResult.NO_SPACE: MissionNoSpace,
    MavMissionResult.INVALID: MissionInvalid,
    **{code: MissionInvalidParam for code in range(6, 13)},
    MavMissionResult.INVALID_SEQUENCE: MissionInvalidSequence,
    MavMissionResult.DENIED: MissionDenied,
    MavMissionResult.OPERATION_CANCELLED: MissionCancelled,
}


def mission_result_error(vehicle: str, operation: str, result: int) -> MissionResultError:
    """The typed error for a MAV_MISSION_RESULT (unknown codes give the base class)."""
    if int(result) == MavMissionResult.ACCEPTED:
        raise ValueError("MAV_MISSION_ACCEPTED is not an error")
    cls = _RESULT_CLASS.get(int(result), MissionResultError)
    return cls(vehicle, operation, result)


class TransferTimeout(LinkError):
    """The vehicle stopped answering during an operation, after every retry.

    Attributes
    ----------
    vehicle, operation : str
        As in :class:`MissionResultError`.
    waiting_for : str
        The message that never came ("MISSION_REQUEST_INT for item 0").
    attempts : int
        How many times the request was sent.
    """

    def __init__(self, vehicle: str, operation: str, waiting_for: str, attempts: int) -> None:
        self.vehicle = vehicle
        self.operation = operation
        self.waiting_for = waiting_for
        self.attempts = attempts
        super().__init__(
            f"{vehicle}: {operation} timed out: no {waiting_for} after {attempts} "
            f"attempt{'s' if attempts != 1 else ''}"
        )


class TransferProtocolError(LinkError):
    """The vehicle broke the mission protocol (a request for an item it cannot want, ...)."""

    def __init__(self, vehicle: str, operation: str, what: str) -> None:
        self.vehicle = vehicle
        self.operation = operation
        super().__init__(f"{vehicle}: {operation} failed: {what}")


class MissionMismatch(LinkError):
    """The mission read back from the vehicle differs from the one sent."""

    def __init__(self, vehicle: str, mission_type: int, difference: str) -> None:
        self.vehicle = vehicle
        self.mission_type = int(mission_type)
        self.difference = difference
        super().__init__(
            f"{vehicle}: {mission_type_name(mission_type)} read back differs from the one "
            f"sent: {difference}"
        )


class HeartbeatTimeout(LinkError):
    """No vehicle heartbeat arrived on a connection in time."""

    def __init__(
        self, url: str, timeout: float, sysid: int | None = None, hint: str = ""
    ) -> None:
        self.url = url
        self.timeout = timeout
        self.sysid = sysid
        who = "a vehicle" if sysid is None else f"vehicle sysid {sysid}"
        super().__init__(f"{url}: no heartbeat from {who} within {timeout:g} s{hint}")


class CommandError(LinkError):
    """A COMMAND_LONG was refused (COMMAND_ACK result other than ACCEPTED)."""

    def __init__(self, vehicle: str, command: str, result: int, text: str) -> None:
        self.vehicle = vehicle
        self.command = command
        self.result = int(result)
        super().__init__(f"{vehicle}: {command} refused: {text}")
