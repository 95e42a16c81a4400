"""One UAV's exported mission: timed MAVLink items, home, fence and sync points.

:class:`UavMission` is what :mod:`mission_export.sampling` makes from a FleetPlan and what every
writer (``.plan``, ``.waypoints``, manifest, routes) reads. It is the firmware-specific *upload
list*:

- PX4 (``firmware="px4"``): the items start with NAV_TAKEOFF at seq 0. PX4 takes its home from
  where it is armed and never stores it in the mission.
- ArduPilot (``firmware="ardupilot"``): seq 0 is the home position (NAV_WAYPOINT, frame
  MAV_FRAME_GLOBAL, altitude AMSL) and the mission proper starts at seq 1, as ArduPilot stores
  and reports it.

A QGroundControl ``.plan`` never lists home among its items (it is ``plannedHomePosition``;
QGroundControl and MAVSDK insert it as item 0 when they load the file for ArduPilot), so
:attr:`UavMission.mission_items` is the list without home for both firmwares. A Mission Planner
``.waypoints`` file always has home as row 0.

Every item has a planned ``arrival`` and ``departure`` (seconds from the common mission start):
for a NAV item the time the vehicle reaches it and leaves it (after its hold), for NAV_DELAY the
arrival at the point where it waits and the end of the wait, for a DO item the moment it runs.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field, replace

import numpy as np
from numpy.typing import NDArray

from .fence import FencePolygon, fence_items
from .items import MavCmd, MavFrame, MissionItem, renumber

__all__ = ["FIRMWARES", "FIRMWARE_TYPE", "SyncPoint", "UavMission", "home_item", "upload_list"]

#: Firmware names accepted by ``--firmware``.
FIRMWARES = ("px4", "ardupilot")
#: MAV_AUTOPILOT value of each firmware (the ``.plan`` firmwareType).
FIRMWARE_TYPE = {"px4": 12, "ardupilot": 3}

Point3 = tuple[float, float, float]


@dataclass(frozen=True)
class SyncPoint:
    """Where one UAV meets its partners at a challenging zone.

    ``role`` is ``"son"`` or ``"father"`` (``mode`` ``"hover"``/``"flyover"`` for fathers);
    ``entry``/``exit`` the zone's planned common times (s); ``seq`` the item of the point where
    this UAV's part starts (the son's or a top father's entry point, a side father's father
    point); ``arrival`` when the items reach it; in ``--sync delays`` mode ``delay_seq`` is the
    NAV_DELAY that holds it there until ``delay_until_utc`` (ISO 8601, whole seconds, UTC) and
    ``release`` that time in mission seconds.
    """

    zone: str
    role: str
    mode: str | None
    entry: float
    exit: float
    seq: int
    arrival: float
    delay_seq: int | None = None
    delay_until_utc: str | None = None
    release: float | None = None


@dataclass(frozen=True, eq=False)
class UavMission:
    """The exported mission of one UAV (see the module docstring for the item list layout).

    ``home_e7`` is the slot (lat, lon degE7), ``home_alt_amsl`` its ground altitude (m AMSL,
    float32-exact), ``home_enu`` the slot in the scenario's ENU frame. ``enu`` holds the ENU
    position of every item, NaN for items without one. ``climb_rate`` and ``descent_rate`` are
    the vertical speeds (m/s) the takeoff and landing legs need to keep the planned times;
    ``acceleration`` the value of the speed model the commanded speeds assume (m/s^2, inf for
    none).
    """

    uav: int
    firmware: str
    alt_frame: str
    sync: str
    home_e7: tuple[int, int]
    home_alt_amsl: float
    home_enu: Point3
    items: tuple[MissionItem, ...]
    arrival: tuple[float, ...]
    departure: tuple[float, ...]
    labels: tuple[str, ...]
    enu: NDArray[np.float64]
    cruise_speed: float
    climb_rate: float
    descent_rate: float
    acceleration: float
    fence: tuple[FencePolygon, ...] = ()
    sync_points: tuple[SyncPoint, ...] = ()
    warnings: tuple[str, ...] = ()
    extra: dict[str, object] = field(default_factory=dict)

    @property
    def has_home_item(self) -> bool:
        """Whether ``items[0]`` is the home position (ArduPilot)."""
        return self.firmware == "ardupilot"

    @property
    def mission_items(self) -> tuple[MissionItem, ...]:
        """The items without home, seq from 0 (the ``.plan`` item list)."""
        if self.has_home_item:
            rest = renumber(self.items[1:])
            return tuple(replace(it, current=int(i == 0)) for i, it in enumerate(rest))
        return self.items

    @property
    def mission_slice(self) -> tuple[MissionItem, ...]:
        """The items without home as they stand in :attr:`items` (seq not renumbered)."""
        return self.items[1:] if self.has_home_item else self.items

    @property
    def home(self) -> MissionItem:
        """The home position as a mission item (row 0 of a ``.waypoints`` file)."""
        return home_item(self.home_e7, self.home_alt_amsl)

    @property
    def fence_items(self) -> tuple[MissionItem, ...]:
        """The fence upload list (mission_type 1)."""
        return fence_items(self.fence)

    @property
    def flight_time(self) -> float:
        """Planned landing time, seconds from mission start."""
        return self.arrival[-1]


def home_item(home_e7: tuple[int, int], alt_amsl: float) -> MissionItem:
    """Home as Mission Planner and ArduPilot write it: seq 0, NAV_WAYPOINT, frame GLOBAL, AMSL."""
    return MissionItem(
        seq=0,
        frame=int(MavFrame.GLOBAL),
        command=int(MavCmd.NAV_WAYPOINT),
        current=1,
        autocontinue=1,
        x=int(home_e7[0]),
        y=int(home_e7[1]),
        z=float(alt_amsl),
    ).on_wire()


def upload_list(
    mission_items: Sequence[MissionItem], firmware: str, home: MissionItem
) -> tuple[MissionItem, ...]:
    """The items to upload to a vehicle of ``firmware``, from the items without home.

    ArduPilot gets ``home`` as seq 0; PX4 does not. Items are renumbered from 0 and only seq 0
    has ``current = 1``.
    """
    items = [home, *mission_items] if firmware == "ardupilot" else list(mission_items)
    return tuple(replace(it, seq=i, current=int(i == 0)) for i, it in enumerate(items))
