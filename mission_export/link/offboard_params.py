"""Parameters of the fleet streamer, and what every setpoint it sends looks like."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from gcsplan.errors import ParameterError, check_option

from .connection import ConnectionParams
from .mav import mavlink

__all__ = ["ON_LOSS", "TYPE_MASK", "StreamParams"]

#: type_mask of every setpoint sent: all of position, velocity, acceleration and yaw; no yaw
#: rate (POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE, bit 11; see :mod:`.offboard`).
TYPE_MASK = mavlink.POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE
#: Choices of what the others do when one vehicle is lost.
ON_LOSS = ("continue", "hold-all")


@dataclass(frozen=True)
class StreamParams:
    """How the fleet is streamed (seconds are fleet-clock seconds).

    Parameters
    ----------
    rate : float
        Setpoints per second per vehicle (>= 20 recommended; PX4 drops out below 2).
    prestream : float
        Seconds of setpoints before the switch to offboard (PX4 wants more than 1).
    start_delay : float
        Seconds from the last vehicle engaged to the common t = 0.
    heartbeat_timeout : float
        Seconds without a vehicle HEARTBEAT after which it is lost.
    on_loss : str
        ``"continue"`` or ``"hold-all"`` (module docstring).
    command_timeout : float
        Seconds to wait for a COMMAND_ACK before resending.
    command_retries : int
        Resends of a command before giving up.
    end_settle : float
        Seconds after its last setpoint before a vehicle is switched to LAND or HOLD.
    finish_timeout : float
        Seconds to wait, after the end action, for a landing vehicle to disarm.
    start_tolerance : float
        Largest horizontal distance (m) between where a vehicle reports itself
        (LOCAL_POSITION_NED) and the first setpoint of its track before engaging; farther, and
        nobody takes off (the track would be flown shifted from where the plan put it).
        0 skips the check.
    liftoff_height, takeoff_lead : float
        ArduPilot (armed in GUIDED on the ground it follows no setpoint): ``takeoff_lead``
        seconds (plus twice the longest fleet-clock pause between the streamer's looks at
        the vehicles) before its track first rises ``liftoff_height`` metres (> 0.5) above
        its start, a MAV_CMD_NAV_TAKEOFF to that height; its setpoints hold it there until the
        track gets there, and take over from then on.
    switch_interval : float or None
        While streaming, the interpreter's thread switch interval is at most this (real
        seconds; Python's default 5 ms is longer than a tick at high rates or speedups, so
        the stream thread would wait for the others); None leaves it alone.
    connection : ConnectionParams
        Our ids, heartbeat rate and the time to wait for each vehicle's first heartbeat.
    """

    rate: float = 20.0
    prestream: float = 1.5
    start_delay: float = 1.0
    heartbeat_timeout: float = 3.0
    on_loss: str = "continue"
    command_timeout: float = 1.0
    command_retries: int = 3
    end_settle: float = 1.0
    finish_timeout: float = 30.0
    start_tolerance: float = 2.0
    liftoff_height: float = 0.6
    takeoff_lead: float = 1.0
    switch_interval: float | None = 0.0005
    connection: ConnectionParams = field(default_factory=ConnectionParams)

    def __post_init__(self) -> None:
        for name in ("rate", "heartbeat_timeout", "command_timeout", "finish_timeout"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise ParameterError(f"stream {name}: expected a number > 0, got {value!r}")
        for name in (
            "prestream",
            "start_delay",
            "end_settle",
            "start_tolerance",
            "takeoff_lead",
        ):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value >= 0):
                raise ParameterError(f"stream {name}: expected a number >= 0, got {value!r}")
        if not (
            isinstance(self.liftoff_height, int | float)
            and math.isfinite(self.liftoff_height)
            and self.liftoff_height > 0.5
        ):
            raise ParameterError(
                f"stream liftoff_height: expected metres > 0.5, got {self.liftoff_height!r}"
            )
        if not (isinstance(self.command_retries, int) and self.command_retries >= 0):
            raise ParameterError(
                f"stream command_retries: expected >= 0, got {self.command_retries!r}"
            )
        check_option("--on-loss", self.on_loss, ON_LOSS)
