"""Client side of the MAVLink command protocol (COMMAND_LONG → COMMAND_ACK) as a state machine.

mavlink.io command protocol: the sender resends COMMAND_LONG on timeout with ``confirmation``
incremented (so the vehicle can tell a resend from a new command), an ACK with
MAV_RESULT_IN_PROGRESS extends the wait, and any other result ends the exchange. Used here for
MAV_CMD_MISSION_START and MAV_CMD_DO_SET_MISSION_CURRENT; it is generic (arming and mode changes
use the same machine). No I/O, no clock: run it with
:func:`mission_export.link.transfer.run_exchange`.
"""

from __future__ import annotations

from typing import Any

from .mav import mavlink
from .results import CommandError, TransferTimeout

__all__ = ["RESULT_TEXT", "CommandMachine", "command_name"]

#: Readable text per MAV_RESULT.
RESULT_TEXT: dict[int, str] = {
    0: "accepted",
    1: "temporarily rejected (MAV_RESULT_TEMPORARILY_REJECTED): try again later",
    2: "denied (MAV_RESULT_DENIED)",
    3: "not supported by the vehicle (MAV_RESULT_UNSUPPORTED)",
    4: "failed (MAV_RESULT_FAILED)",
    5: "in progress",
    6: "cancelled (MAV_RESULT_CANCELLED)",
    7: "accepted only as COMMAND_LONG (MAV_RESULT_COMMAND_LONG_ONLY)",
    8: "accepted only as COMMAND_INT (MAV_RESULT_COMMAND_INT_ONLY)",
    9: "the frame is not supported (MAV_RESULT_COMMAND_UNSUPPORTED_MAV_FRAME)",
}


def command_name(command: int) -> str:
    """``MAV_CMD_MISSION_START`` for 300, or ``command 12345``."""
    enum = mavlink.enums.get("MAV_CMD", {})
    entry = enum.get(int(command))
    return entry.name if entry is not None else f"command {int(command)}"


class CommandMachine:
    """Send one COMMAND_LONG and wait for its COMMAND_ACK.

    Parameters
    ----------
    command : int
        MAV_CMD.
    params : sequence of 7 floats
        param1..param7.
    target : (int, int)
        Vehicle system and component id.
    vehicle : str
        Name of the vehicle in errors.
    timeout : float
        Seconds to wait for the ACK before resending.
    retries : int
        Resends before giving up.

    Attributes
    ----------
    result : int or None
        The final MAV_RESULT (ACCEPTED when :attr:`error` is None and :attr:`done`).
    """

    def __init__(
        self,
        command: int,
        params: tuple[float, ...] | list[float],
        target: tuple[int, int],
        vehicle: str,
        timeout: float,
        retries: int,
    ) -> None:
        values = [float(p) for p in params] + [0.0] * (7 - len(params))
        if len(values) != 7:
            raise ValueError("a COMMAND_LONG has 7 parameters")
        self.command = int(command)
        self.params = values
        self.target = target
        self.vehicle = vehicle
        self.operation = command_name(command)
        self.timeout = float(timeout)
        self.retries = int(retries)
        self.deadline = 0.0
        self.done = False
        self.error: Exception | None = None
        self.result: int | None = None
        self._confirmation = 0

    def _message(self) -> Any:
        return mavlink.MAVLink_command_long_message(
            *self.target, self.command, self._confirmation, *self.params
        )

    def start(self, now: float) -> list[Any]:
        """Send the command."""
        self.deadline = now + self.timeout
        return [self._message()]

    def on_message(self, msg: Any, now: float) -> list[Any]:
        """Handle a COMMAND_ACK for this command; other messages are ignored."""
        if self.done or msg.get_type() != "COMMAND_ACK" or int(msg.command) != self.command:
            return []
        result = int(msg.result)
        if result == mavlink.MAV_RESULT_IN_PROGRESS:
            self.deadline = now + self.timeout
            return []
        self.result = result
        self.done = True
        if result != mavlink.MAV_RESULT_ACCEPTED:
            text = RESULT_TEXT.get(result, f"MAV_RESULT {result}")
            self.error = CommandError(self.vehicle, self.operation, result, text)
        return []

    def on_timeout(self, now: float) -> list[Any]:
        """No ACK in time: resend with the next confirmation number, or give up."""
        if self.done:
            return []
        if self._confirmation >= self.retries:
            self.error = TransferTimeout(
                self.vehicle, self.operation, "COMMAND_ACK", self._confirmation + 1
            )
            self.done = True
            return []
        self._confirmation += 1
        self.deadline = now + self.timeout
        return [self._message()]
