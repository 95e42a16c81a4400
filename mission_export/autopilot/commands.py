"""The command protocol on the vehicle: COMMAND_LONG / COMMAND_INT handlers and COMMAND_ACK.

Each handler takes the vehicle and a :class:`CommandRequest` and returns ``(MAV_RESULT,
reason)``; the vehicle answers COMMAND_ACK with the result and, when a command is refused, says
why in a STATUSTEXT and in its log (COMMAND_ACK has no text). :data:`DEFAULT_COMMANDS` is copied
into each vehicle's ``commands`` table, where a handler can be added or replaced.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

from gcsplan.geodesy import e7_to_deg

from ..items import MavFrame
from ..link.mav import mavlink
from .flavours import FlightMode
from .items_check import GLOBAL_FRAMES
from .telemetry import BUILDERS, STREAMABLE

if TYPE_CHECKING:
    from .vehicle import Vehicle

__all__ = ["DEFAULT_COMMANDS", "FORCE_MAGIC", "CommandHandler", "CommandRequest", "Outcome"]

M = mavlink
#: param2 of MAV_CMD_COMPONENT_ARM_DISARM that forces arming/disarming.
FORCE_MAGIC = 21196
Outcome = tuple[int, str]
OK: Outcome = (M.MAV_RESULT_ACCEPTED, "")


@dataclass(frozen=True)
class CommandRequest:
    """One received command.

    ``params`` are param1..param7; for COMMAND_INT in a global frame, param5/param6 are
    converted from degE7 to degrees and param7 is the altitude in ``frame``.
    """

    command: int
    params: tuple[float, ...]
    source: tuple[int, int]
    frame: int | None = None
    confirmation: int = 0

    @classmethod
    def from_message(cls, msg: object) -> CommandRequest:
        """Build from a COMMAND_LONG or COMMAND_INT message."""
        m = msg
        src = (int(m.get_srcSystem()), int(m.get_srcComponent()))  # type: ignore[attr-defined]
        p = [float(getattr(m, f"param{i}")) for i in range(1, 5)]
        if m.get_type() == "COMMAND_INT":  # type: ignore[attr-defined]
            frame = int(m.frame)  # type: ignore[attr-defined]
            if frame in GLOBAL_FRAMES:
                x, y = float(e7_to_deg(m.x)), float(e7_to_deg(m.y))  # type: ignore[attr-defined]
            else:
                x, y = float(m.x), float(m.y)  # type: ignore[attr-defined]
            return cls(int(m.command), (*p, x, y, float(m.z)), src, frame)  # type: ignore[attr-defined]
        rest = [float(getattr(m, f"param{i}")) for i in range(5, 8)]
        return cls(int(m.command), (*p, *rest), src, None, int(m.confirmation))  # type: ignore[attr-defined]

    def param(self, i: int) -> float:
        """param``i`` (1..7)."""
        return self.params[i - 1]

    def int_param(self, i: int, default: int = -1) -> int:
        """param``i`` as an integer; ``default`` when NaN or infinite (ground stations send NaN
        for "unused")."""
        value = self.params[i - 1]
        return int(value) if math.isfinite(value) else default


CommandHandler = Callable[["Vehicle", CommandRequest], Outcome]


def _denied(reason: str) -> Outcome:
    return (M.MAV_RESULT_DENIED, reason)


def arm_disarm(v: Vehicle, c: CommandRequest) -> Outcome:
    """MAV_CMD_COMPONENT_ARM_DISARM: param1 1 arm / 0 disarm, param2 21196 forces."""
    force = c.int_param(2) == FORCE_MAGIC
    reason = v.arm(force) if c.param(1) >= 0.5 else v.disarm(force)
    return OK if reason is None else _denied(reason)


def set_mode(v: Vehicle, c: CommandRequest) -> Outcome:
    """MAV_CMD_DO_SET_MODE: base mode param1, custom mode param2 (PX4: + sub mode param3)."""
    mode = v.flavour.mode_from_command(c.param(1), c.param(2), c.param(3))
    if mode is None:
        return _denied(f"unknown {v.flavour.name} mode {c.param(2):g}/{c.param(3):g}")
    reason = v.set_mode(mode)
    return OK if reason is None else _denied(reason)


def mission_start(v: Vehicle, c: CommandRequest) -> Outcome:
    """MAV_CMD_MISSION_START: switch to mission mode and run from item param1."""
    if not v.executor.has_mission():
        return _denied("no mission")
    if not v.armed and v.flavour.mission_start_needs_armed:
        return (M.MAV_RESULT_FAILED, "mission start: not armed")
    first = int(c.param(1)) if math.isfinite(c.param(1)) and c.param(1) >= 0 else None
    reason = v.set_mode(FlightMode.MISSION, first_item=first)
    return OK if reason is None else _denied(reason)


def takeoff(v: Vehicle, c: CommandRequest) -> Outcome:
    """MAV_CMD_NAV_TAKEOFF: climb to param7 (PX4: AMSL, ArduPilot: above home)."""
    alt = c.param(7)
    if not math.isfinite(alt):
        height = v.params.takeoff_altitude
    elif v.flavour.takeoff_alt_amsl and (
        c.frame is None
        or c.frame not in (MavFrame.GLOBAL_RELATIVE_ALT, MavFrame.GLOBAL_RELATIVE_ALT_INT)
    ):
        height = alt - v.frame.alt
    else:
        height = alt
    reason = v.takeoff(height)
    return OK if reason is None else _denied(reason)


def land(v: Vehicle, c: CommandRequest) -> Outcome:
    """MAV_CMD_NAV_LAND: land here."""
    reason = v.set_mode(FlightMode.LAND)
    return OK if reason is None else _denied(reason)


def return_to_launch(v: Vehicle, c: CommandRequest) -> Outcome:
    """MAV_CMD_NAV_RETURN_TO_LAUNCH."""
    reason = v.set_mode(FlightMode.RTL)
    return OK if reason is None else _denied(reason)


def reposition(v: Vehicle, c: CommandRequest) -> Outcome:
    """MAV_CMD_DO_REPOSITION: fly to lat param5, lon param6, alt param7 (NaN keeps) and hover."""
    speed = c.param(1) if math.isfinite(c.param(1)) and c.param(1) > 0 else None
    reason = v.reposition(c.param(5), c.param(6), c.param(7), speed, c.frame)
    return OK if reason is None else _denied(reason)


def change_speed(v: Vehicle, c: CommandRequest) -> Outcome:
    """MAV_CMD_DO_CHANGE_SPEED: param2 m/s for the legs from now on."""
    if not (math.isfinite(c.param(2)) and c.param(2) > 0):
        return _denied(f"speed {c.param(2):g} m/s")
    v.executor.speed = float(c.param(2))
    return OK


def set_mission_current(v: Vehicle, c: CommandRequest) -> Outcome:
    """MAV_CMD_DO_SET_MISSION_CURRENT: param1 the item to continue from."""
    reason = v.set_mission_current(c.int_param(1))
    return OK if reason is None else _denied(reason)


def request_message(v: Vehicle, c: CommandRequest) -> Outcome:
    """MAV_CMD_REQUEST_MESSAGE: param1 the message id; it is sent right after the ACK."""
    msg_id = c.int_param(1)
    if msg_id not in BUILDERS:
        return (M.MAV_RESULT_UNSUPPORTED, f"message {msg_id} not available")
    v.after_ack(lambda: v.send(BUILDERS[msg_id](v)))
    return OK


def request_autopilot_capabilities(v: Vehicle, c: CommandRequest) -> Outcome:
    """MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES (legacy): AUTOPILOT_VERSION."""
    v.after_ack(lambda: v.send(BUILDERS[M.MAVLINK_MSG_ID_AUTOPILOT_VERSION](v)))
    return OK


def set_message_interval(v: Vehicle, c: CommandRequest) -> Outcome:
    """MAV_CMD_SET_MESSAGE_INTERVAL: param1 message id, param2 interval µs (-1 off, 0 default)."""
    msg_id, interval_us = c.int_param(1), c.param(2)
    if msg_id not in STREAMABLE:
        return (M.MAV_RESULT_UNSUPPORTED, f"message {msg_id} cannot be streamed")
    if not math.isfinite(interval_us):
        return (M.MAV_RESULT_DENIED, f"interval {interval_us} us")
    if interval_us == 0:
        hz = v.default_rates().get(msg_id, 0.0)
    elif interval_us < 0:
        hz = 0.0
    else:
        hz = 1e6 / interval_us
    v.streams.set_rate(msg_id, hz, v.now())
    return OK


def set_home(v: Vehicle, c: CommandRequest) -> Outcome:
    """MAV_CMD_DO_SET_HOME: refused, home is fixed at the simulation's start position."""
    return (M.MAV_RESULT_UNSUPPORTED, "home is fixed in this simulation")


DEFAULT_COMMANDS: dict[int, CommandHandler] = {
    M.MAV_CMD_COMPONENT_ARM_DISARM: arm_disarm,
    M.MAV_CMD_DO_SET_MODE: set_mode,
    M.MAV_CMD_MISSION_START: mission_start,
    M.MAV_CMD_NAV_TAKEOFF: takeoff,
    M.MAV_CMD_NAV_LAND: land,
    M.MAV_CMD_NAV_RETURN_TO_LAUNCH: return_to_launch,
    M.MAV_CMD_DO_REPOSITION: reposition,
    M.MAV_CMD_DO_CHANGE_SPEED: change_speed,
    M.MAV_CMD_DO_SET_MISSION_CURRENT: set_mission_current,
    M.MAV_CMD_REQUEST_MESSAGE: request_message,
    M.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES: request_autopilot_capabilities,
    M.MAV_CMD_SET_MESSAGE_INTERVAL: set_message_interval,
    M.MAV_CMD_DO_SET_HOME: set_home,
}
