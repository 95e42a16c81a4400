"""How a plan becomes mission items: :class:`SamplingParams` (see :mod:`.sampling`)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from datetime import datetime

from gcsplan.errors import ParameterError, check_option

from .mission import FIRMWARES

__all__ = ["SamplingParams"]


@dataclass(frozen=True)
class SamplingParams:
    """How a plan becomes mission items.

    Parameters
    ----------
    tolerance : float
        Largest distance (m) between a straight leg and the planned polynomial (default 1).
    firmware : str
        ``"px4"`` or ``"ardupilot"``: home handling and "no change" parameters (NaN yaw on PX4).
    alt_frame : str
        ``"relative"`` (MAV_FRAME_GLOBAL_RELATIVE_ALT, metres above the UAV's home) or
        ``"amsl"`` (MAV_FRAME_GLOBAL, ground altitude plus height).
    sync : str
        ``"speeds"`` (timing by commanded speeds only) or ``"delays"`` (NAV_DELAY until each
        zone entry; needs ``start_utc``).
    start_utc : datetime or None
        The UTC instant of mission time 0 (timezone-aware).
    acceleration : float or None
        Acceleration of the speed model, m/s^2; None uses the plan's ``max_acceleration``,
        ``inf`` assumes instant speed changes.
    accept_radius_stop, accept_radius_pass : float
        Acceptance radius (param2, m) at points where the UAV stops, and at pass-through
        points (capped at half the shorter neighbouring leg).
    sync_margin : float
        Seconds a UAV arrives at a sync point before its NAV_DELAY releases it, flown with the
        speed model (default 2): a UAV late for a time-of-day delay waits a day on ArduPilot.
    min_hold : float
        Holds shorter than this (s) are flown through; their time goes to the next leg.
    takeoff_alt : float
        Lowest NAV_TAKEOFF altitude above the slot (m; PX4's MIS_TAKEOFF_ALT is 2.5 by
        default). A plan that climbs from its slot on a slope is joined at this height.
    """

    tolerance: float = 1.0
    firmware: str = "px4"
    alt_frame: str = "relative"
    sync: str = "speeds"
    start_utc: datetime | None = None
    acceleration: float | None = None
    accept_radius_stop: float = 1.0
    accept_radius_pass: float = 2.0
    sync_margin: float = 2.0
    min_hold: float = 0.05
    takeoff_alt: float = 2.5

    def __post_init__(self) -> None:
        for name in ("tolerance", "accept_radius_stop", "accept_radius_pass", "takeoff_alt"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ParameterError(f"{name}: expected a number > 0 m, got {v!r}")
        check_option("firmware", self.firmware, FIRMWARES)
        check_option("alt_frame", self.alt_frame, ("relative", "amsl"))
        check_option("sync", self.sync, ("speeds", "delays"))
        if self.acceleration is not None and not self.acceleration > 0:
            raise ParameterError(f"acceleration: expected > 0 m/s^2, got {self.acceleration!r}")
        if not (self.sync_margin >= 0 and self.min_hold >= 0):
            raise ParameterError("sync_margin and min_hold must be >= 0 s")
        if self.start_utc is not None and self.start_utc.utcoffset() is None:
            raise ParameterError("start_utc: the time needs a time zone (e.g. ...Z or +00:00)")
        if self.sync == "delays" and self.start_utc is None:
            raise ParameterError("sync 'delays' needs the mission start time (--start-utc)")
