"""Mission items with MISSION_ITEM_INT semantics, and the frames and commands we use.

A :class:`MissionItem` is one row of a MAVLink mission: ``x``/``y`` are latitude
and longitude as integer degE7 (for NAV commands in a global frame), ``z`` is
the altitude in metres in ``frame``. Conversions to and from degrees go through
:func:`gcsplan.geodesy.deg_to_e7` / :func:`gcsplan.geodesy.e7_to_deg` only.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass, replace
from enum import IntEnum

import numpy as np
from numpy.typing import ArrayLike

from gcsplan.geodesy import deg_to_e7, e7_to_deg

__all__ = [
    "MavCmd",
    "MavFrame",
    "MissionItem",
    "MissionType",
    "SpeedType",
    "renumber",
    "wire_float",
    "wire_floats",
]


class MavFrame(IntEnum):
    """MAV_FRAME values used in missions."""

    GLOBAL = 0
    """Altitude above mean sea level (AMSL)."""
    LOCAL_NED = 1
    MISSION = 2
    """Not a position: command parameters only (DO_ commands)."""
    GLOBAL_RELATIVE_ALT = 3
    """Altitude relative to the home position."""
    LOCAL_ENU = 4
    GLOBAL_INT = 5
    GLOBAL_RELATIVE_ALT_INT = 6
    GLOBAL_TERRAIN_ALT = 10


class MavCmd(IntEnum):
    """MAV_CMD values this project writes or executes."""

    NAV_WAYPOINT = 16
    """param1 hold (s), param2 acceptance radius (m), param3 pass radius, param4 yaw (deg)."""
    NAV_LOITER_UNLIM = 17
    NAV_LOITER_TURNS = 18
    NAV_LOITER_TIME = 19
    """param1 time (s), param3 radius (m)."""
    NAV_RETURN_TO_LAUNCH = 20
    NAV_LAND = 21
    NAV_TAKEOFF = 22
    """param1 pitch, param4 yaw; z is the takeoff altitude."""
    NAV_DELAY = 93
    """param1 delay (s, -1 to use the time of day), param2..4 hour, minute, second (UTC)."""
    DO_CHANGE_SPEED = 178
    """param1 speed type (1 ground speed), param2 speed (m/s), param3 throttle (-1 no change)."""
    FENCE_POLYGON_VERTEX_INCLUSION = 5001
    """param1 vertex count of the polygon; x/y the vertex."""
    FENCE_POLYGON_VERTEX_EXCLUSION = 5002
    FENCE_CIRCLE_INCLUSION = 5003
    FENCE_CIRCLE_EXCLUSION = 5004
    NAV_RALLY_POINT = 5100


class SpeedType(IntEnum):
    """DO_CHANGE_SPEED param1: which speed param2 sets."""

    AIRSPEED = 0
    GROUND_SPEED = 1
    CLIMB_SPEED = 2
    DESCENT_SPEED = 3


class MissionType(IntEnum):
    """MAV_MISSION_TYPE."""

    MISSION = 0
    FENCE = 1
    RALLY = 2
    ALL = 255


#: Commands whose x/y/z are a position (the others carry parameters only).
POSITION_COMMANDS = frozenset(
    {
        MavCmd.NAV_WAYPOINT,
        MavCmd.NAV_LOITER_UNLIM,
        MavCmd.NAV_LOITER_TURNS,
        MavCmd.NAV_LOITER_TIME,
        MavCmd.NAV_LAND,
        MavCmd.NAV_TAKEOFF,
        MavCmd.FENCE_POLYGON_VERTEX_INCLUSION,
        MavCmd.FENCE_POLYGON_VERTEX_EXCLUSION,
        MavCmd.FENCE_CIRCLE_INCLUSION,
        MavCmd.FENCE_CIRCLE_EXCLUSION,
        MavCmd.NAV_RALLY_POINT,
    }
)


@dataclass(frozen=True)
class MissionItem:
    """One MISSION_ITEM_INT.

    Parameters
    ----------
    seq : int
        Position in the mission, from 0.
    frame : int
        MAV_FRAME (see :class:`MavFrame`).
    command : int
        MAV_CMD (see :class:`MavCmd`).
    current : int
        1 for the item to start from, else 0.
    autocontinue : int
        1 to go on to the next item when this one completes.
    param1..param4 : float
        Command parameters (NaN allowed where MAVLink allows "no change").
    x, y : int
        Latitude and longitude, degE7 (0 for commands without a position).
    z : float
        Altitude, metres, in ``frame``.
    mission_type : int
        MAV_MISSION_TYPE: 0 mission, 1 fence, 2 rally.
    """

    seq: int
    frame: int
    command: int
    current: int = 0
    autocontinue: int = 1
    param1: float = 0.0
    param2: float = 0.0
    param3: float = 0.0
    param4: float = 0.0
    x: int = 0
    y: int = 0
    z: float = 0.0
    mission_type: int = MissionType.MISSION

    @classmethod
    def at(
        cls,
        seq: int,
        command: int,
        lat: float,
        lon: float,
        alt: float,
        frame: int = MavFrame.GLOBAL_RELATIVE_ALT_INT,
        **params: float,
    ) -> MissionItem:
        """An item at a position given in degrees (converted to degE7 here)."""
        return cls(
            seq=seq,
            frame=int(frame),
            command=int(command),
            x=int(deg_to_e7(lat)),
            y=int(deg_to_e7(lon)),
            z=float(alt),
            **params,  # type: ignore[arg-type]
        )

    @property
    def lat(self) -> float:
        """Latitude, degrees."""
        return float(e7_to_deg(self.x))

    @property
    def lon(self) -> float:
        """Longitude, degrees."""
        return float(e7_to_deg(self.y))

    @property
    def params(self) -> tuple[float, float, float, float]:
        """(param1, param2, param3, param4)."""
        return (self.param1, self.param2, self.param3, self.param4)

    def fields(
        self,
    ) -> tuple[int, int, int, int, int, float, float, float, float, int, int, float, int]:
        """(seq, frame, command, current, autocontinue, param1..param4, x, y, z, mission_type):
        the order of this class's fields, and of MAVSDK's raw ``MissionItem`` constructor."""
        return (
            self.seq,
            self.frame,
            self.command,
            self.current,
            self.autocontinue,
            self.param1,
            self.param2,
            self.param3,
            self.param4,
            self.x,
            self.y,
            self.z,
            self.mission_type,
        )

    @property
    def has_position(self) -> bool:
        """Whether x/y/z are a position for this command."""
        return self.command in POSITION_COMMANDS

    @classmethod
    def of(
        cls,
        seq: int,
        frame: int,
        command: int,
        current: int,
        autocontinue: int,
        param1: float,
        param2: float,
        param3: float,
        param4: float,
        x: int,
        y: int,
        z: float,
    ) -> MissionItem:
        """The item ``MissionItem(seq, frame, ..., z)`` (mission_type MISSION), made faster.

        For code that makes thousands of items from values it has already checked: the
        fields are stored as given, without the frozen dataclass's per-field ``__setattr__``
        calls (about three times cheaper). The result equals, hashes and prints as the
        item the constructor makes.
        """
        item = _new(cls)
        _set(
            item,
            "__dict__",
            {
                "seq": seq,
                "frame": frame,
                "command": command,
                "current": current,
                "autocontinue": autocontinue,
                "param1": param1,
                "param2": param2,
                "param3": param3,
                "param4": param4,
                "x": x,
                "y": y,
                "z": z,
                "mission_type": _MISSION,
            },
        )
        return item

    def on_wire(self) -> MissionItem:
        """The item as MISSION_ITEM_INT carries it: params 1-4 and z rounded to float32.

        An item built from float64 values changes on its way through MAVLink; items made with
        this method survive upload, download and every file format here bit for bit.
        """
        return replace(
            self,
            param1=wire_float(self.param1),
            param2=wire_float(self.param2),
            param3=wire_float(self.param3),
            param4=wire_float(self.param4),
            z=wire_float(self.z),
        )


_new = object.__new__
_set = object.__setattr__
_MISSION = MissionType.MISSION
_FLOAT32 = struct.Struct("<f")


def wire_float(value: float) -> float:
    """``value`` rounded to the nearest float32, as a MAVLink float field holds it (NaN stays).

    Beyond the float32 range the result is +-inf (with numpy's overflow warning).
    """
    try:  # struct's C cast rounds as numpy does, and is several times cheaper per call
        return float(_FLOAT32.unpack(_FLOAT32.pack(value))[0])
    except OverflowError:
        return float(np.float32(value))


def wire_floats(values: ArrayLike) -> list[float]:
    """:func:`wire_float` of every value, vectorised: a list of Python floats."""
    single = np.asarray(values, dtype=np.float64).astype(np.float32)
    out: list[float] = single.astype(np.float64).tolist()
    return out


def renumber(items: list[MissionItem] | tuple[MissionItem, ...]) -> list[MissionItem]:
    """The same items with ``seq`` = 0, 1, 2, ... in order."""
    return [replace(it, seq=i) for i, it in enumerate(items)]
