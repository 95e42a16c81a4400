"""How a plan becomes mission items: :class:`SamplingParams` (see :mod:`.sampling`)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from datetime import datetime

from gcsplan.errors import ParameterError, check_option

from .mission import FIRMWARES

__all__ = ["STOP_HOLD", "SamplingParams"]

#: Default hold (s) at a point where the plan rests without holding, per firmware.
STOP_HOLD = {"px4": 0.1, "ardupilot": 1.0}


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
    accept_radius_stop : float
        Acceptance radius (param2, m) at points where the UAV stops.
    accept_radius_pass, accept_radius_min : float
        Largest and smallest acceptance radius (m) of a pass-through point. Each one gets the
        radius its corner needs at the leg's speed (about 1 m on gentle turns), never more
        than half the shorter neighbouring leg, and less where the corner the vehicle cuts
        would reach into an obstacle (:mod:`mission_export.radii`).
    sync_margin : float
        Seconds a UAV arrives at a sync point before its NAV_DELAY releases it, flown with the
        speed model (default 2): a UAV late for a time-of-day delay waits a day on ArduPilot.
    min_hold : float
        Holds shorter than this (s) are flown through; their time goes to the next leg.
    takeoff_alt : float
        Lowest NAV_TAKEOFF altitude above the slot (m; PX4's MIS_TAKEOFF_ALT is 2.5 by
        default). A plan that climbs from its slot on a slope is joined at this height.
    track_margin : float
        Clearance (m) the items keep from the plan's inflated obstacles where the trajectory
        leaves room for it, so that a vehicle's tracking errors stay outside them: chords are
        placed within ``tolerance - track_margin`` of the polynomial, then points closer than
        this to an obstacle are moved away from it by up to this much (0: none; below
        ``tolerance``).
    stop_hold : float or None
        Hold (param1, s) at a point where the plan comes to rest without holding (a son's zone
        entry and exit, a corner it stops at): a waypoint without a hold is flown through, so
        the vehicle would not stop. None: 0.1 s for PX4, 1 s for ArduPilot (which keeps whole
        seconds). The time is taken from the leg after it.
    """

    tolerance: float = 1.0
    firmware: str = "px4"
    alt_frame: str = "relative"
    sync: str = "speeds"
    start_utc: datetime | None = None
    acceleration: float | None = None
    accept_radius_stop: float = 1.0
    accept_radius_pass: float = 2.0
    accept_radius_min: float = 0.1
    sync_margin: float = 2.0
    min_hold: float = 0.05
    takeoff_alt: float = 2.5
    track_margin: float = 0.15
    stop_hold: float | None = None

    def __post_init__(self) -> None:
        for name in (
            "tolerance",
            "accept_radius_stop",
            "accept_radius_pass",
            "accept_radius_min",
            "takeoff_alt",
        ):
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
        if self.accept_radius_min > self.accept_radius_pass:
            raise ParameterError(
                f"accept_radius_min {self.accept_radius_min:g} m is above accept_radius_pass "
                f"{self.accept_radius_pass:g} m"
            )
        if not (0.0 <= self.track_margin < self.tolerance):
            raise ParameterError(
                f"track_margin: expected 0 <= m < the tolerance {self.tolerance:g} m, "
                f"got {self.track_margin!r}"
            )
        if self.stop_hold is not None and not (
            math.isfinite(self.stop_hold) and self.stop_hold > 0
        ):
            raise ParameterError(f"stop_hold: expected a number > 0 s, got {self.stop_hold!r}")
        if self.sync == "delays" and self.start_utc is None:
            raise ParameterError("sync 'delays' needs the mission start time (--start-utc)")

    @property
    def rest_hold(self) -> float:
        """The hold (s) at a point where the plan rests without holding (``stop_hold``)."""
        return STOP_HOLD[self.firmware] if self.stop_hold is None else self.stop_hold
