"""What the simulated vehicle accepts as a mission item, and item <-> message conversion.

:func:`check_item` gives the MAV_MISSION_RESULT a vehicle answers for one uploaded item: the
frame (global frames only for positions, as PX4 and ArduPilot), the command (what
:mod:`.executor` can fly, fence and rally items in their own lists) and the parameters.
"""

from __future__ import annotations

import math
import struct
import zlib
from collections.abc import Sequence

from gcsplan.geodesy import deg_to_e7, e7_to_deg

from ..items import POSITION_COMMANDS, MavCmd, MavFrame, MissionItem, MissionType
from ..link.mav import mavlink

__all__ = [
    "FENCE_COMMANDS",
    "GLOBAL_FRAMES",
    "MISSION_COMMANDS",
    "RALLY_COMMANDS",
    "check_item",
    "item_from_message",
    "item_to_message",
    "plan_id",
]

#: Frames whose x/y are latitude/longitude.
GLOBAL_FRAMES: frozenset[int] = frozenset(
    int(f)
    for f in (
        MavFrame.GLOBAL,
        MavFrame.GLOBAL_RELATIVE_ALT,
        MavFrame.GLOBAL_INT,
        MavFrame.GLOBAL_RELATIVE_ALT_INT,
    )
)
#: Frames accepted for items without a position.
PARAM_FRAMES: frozenset[int] = GLOBAL_FRAMES | {int(MavFrame.MISSION)}
_POSITION: frozenset[int] = frozenset(int(c) for c in POSITION_COMMANDS)

#: Commands the executor flies.
MISSION_COMMANDS = frozenset(
    {
        MavCmd.NAV_WAYPOINT,
        MavCmd.NAV_LOITER_UNLIM,
        MavCmd.NAV_LOITER_TIME,
        MavCmd.NAV_RETURN_TO_LAUNCH,
        MavCmd.NAV_LAND,
        MavCmd.NAV_TAKEOFF,
        MavCmd.NAV_DELAY,
        MavCmd.DO_CHANGE_SPEED,
    }
)
FENCE_COMMANDS = frozenset(
    {
        MavCmd.FENCE_POLYGON_VERTEX_INCLUSION,
        MavCmd.FENCE_POLYGON_VERTEX_EXCLUSION,
        MavCmd.FENCE_CIRCLE_INCLUSION,
        MavCmd.FENCE_CIRCLE_EXCLUSION,
    }
)
RALLY_COMMANDS = frozenset({MavCmd.NAV_RALLY_POINT})
_BY_TYPE = {
    MissionType.MISSION: MISSION_COMMANDS,
    MissionType.FENCE: FENCE_COMMANDS,
    MissionType.RALLY: RALLY_COMMANDS,
}
_MAX_SPEED = 100.0  # m/s; a DO_CHANGE_SPEED above this is a typo, not a plan

R = mavlink


def check_item(item: MissionItem, mission_type: int) -> tuple[int, str]:
    """Return ``(MAV_MISSION_RESULT, reason)`` for one uploaded item (ACCEPTED, "" if fine)."""
    allowed = _BY_TYPE.get(MissionType(mission_type), frozenset())
    if item.command not in allowed:
        return R.MAV_MISSION_UNSUPPORTED, f"command {item.command} not supported in this list"
    positional = item.command in POSITION_COMMANDS
    if item.frame not in (GLOBAL_FRAMES if positional else PARAM_FRAMES):
        return R.MAV_MISSION_UNSUPPORTED_FRAME, f"frame {item.frame}"
    if positional:
        if abs(item.x) > 900_000_000:
            return R.MAV_MISSION_INVALID_PARAM5_X, f"latitude {item.x} degE7"
        if abs(item.y) > 1_800_000_000:
            return R.MAV_MISSION_INVALID_PARAM6_Y, f"longitude {item.y} degE7"
        if not math.isfinite(item.z):
            return R.MAV_MISSION_INVALID_PARAM7, f"altitude {item.z}"
    p1, p2, p3, p4 = item.params
    cmd = item.command
    if cmd == MavCmd.NAV_WAYPOINT:
        if not (math.isnan(p1) or p1 >= 0) or math.isinf(p1):
            return R.MAV_MISSION_INVALID_PARAM1, f"hold time {p1} s"
        if not (math.isnan(p2) or p2 >= 0) or math.isinf(p2):
            return R.MAV_MISSION_INVALID_PARAM2, f"acceptance radius {p2} m"
    elif cmd == MavCmd.NAV_LOITER_TIME:
        if not (math.isfinite(p1) and p1 >= 0):
            return R.MAV_MISSION_INVALID_PARAM1, f"loiter time {p1} s"
    elif cmd == MavCmd.NAV_DELAY:
        if p1 == -1:
            for value, top, code, what in (
                (p2, 23, R.MAV_MISSION_INVALID_PARAM2, "hour"),
                (p3, 59, R.MAV_MISSION_INVALID_PARAM3, "minute"),
                (p4, 59, R.MAV_MISSION_INVALID_PARAM4, "second"),
            ):
                if not (math.isfinite(value) and value == int(value) and -1 <= value <= top):
                    return code, f"{what} {value}"
        elif not (math.isfinite(p1) and p1 >= 0):
            return R.MAV_MISSION_INVALID_PARAM1, f"delay {p1} s"
    elif cmd == MavCmd.DO_CHANGE_SPEED:
        if not (math.isfinite(p1) and p1 in (0, 1, 2, 3)):
            return R.MAV_MISSION_INVALID_PARAM1, f"speed type {p1}"
        if not (math.isnan(p2) or p2 in (-1, -2) or 0 <= p2 <= _MAX_SPEED):
            return R.MAV_MISSION_INVALID_PARAM2, f"speed {p2} m/s"
    elif cmd in (MavCmd.FENCE_POLYGON_VERTEX_INCLUSION, MavCmd.FENCE_POLYGON_VERTEX_EXCLUSION):
        if not (math.isfinite(p1) and p1 == int(p1) and p1 >= 3):
            return R.MAV_MISSION_INVALID_PARAM1, f"polygon vertex count {p1}"
    elif cmd in (MavCmd.FENCE_CIRCLE_INCLUSION, MavCmd.FENCE_CIRCLE_EXCLUSION):
        if not (math.isfinite(p1) and p1 > 0):
            return R.MAV_MISSION_INVALID_PARAM1, f"circle radius {p1} m"
    return R.MAV_MISSION_ACCEPTED, ""


def item_from_message(msg: object) -> MissionItem:
    """A :class:`MissionItem` from a MISSION_ITEM_INT or (legacy, float) MISSION_ITEM message."""
    m = msg
    x, y = m.x, m.y  # type: ignore[attr-defined]
    if m.get_type() == "MISSION_ITEM":  # type: ignore[attr-defined]
        # Float degrees in a global frame for positions; raw numbers otherwise.
        if int(m.command) in _POSITION and int(m.frame) in GLOBAL_FRAMES:  # type: ignore[attr-defined]
            x, y = int(deg_to_e7(x)), int(deg_to_e7(y))
        else:
            x, y = round(x), round(y)
    return MissionItem(
        seq=int(m.seq),  # type: ignore[attr-defined]
        frame=int(m.frame),  # type: ignore[attr-defined]
        command=int(m.command),  # type: ignore[attr-defined]
        current=int(m.current),  # type: ignore[attr-defined]
        autocontinue=int(m.autocontinue),  # type: ignore[attr-defined]
        param1=float(m.param1),  # type: ignore[attr-defined]
        param2=float(m.param2),  # type: ignore[attr-defined]
        param3=float(m.param3),  # type: ignore[attr-defined]
        param4=float(m.param4),  # type: ignore[attr-defined]
        x=int(x),
        y=int(y),
        z=float(m.z),  # type: ignore[attr-defined]
        mission_type=int(getattr(m, "mission_type", 0)),
    )


def item_to_message(item: MissionItem, target: tuple[int, int], as_float: bool = False) -> object:
    """The MISSION_ITEM_INT (or, with ``as_float``, legacy MISSION_ITEM) carrying ``item``."""
    args = (item.frame, item.command, item.current, item.autocontinue, *item.params)
    if as_float:
        if item.has_position and item.frame in GLOBAL_FRAMES:
            x, y = float(e7_to_deg(item.x)), float(e7_to_deg(item.y))
        else:
            x, y = float(item.x), float(item.y)
        return R.MAVLink_mission_item_message(
            target[0], target[1], item.seq, *args, x, y, item.z, item.mission_type
        )
    return R.MAVLink_mission_item_int_message(
        target[0], target[1], item.seq, *args, item.x, item.y, item.z, item.mission_type
    )


_PACK = struct.Struct("<HBBBBffffiif")


def plan_id(items: Sequence[MissionItem]) -> int:
    """A CRC32 over the items' wire fields; 0 for no items (as mavlink.io's opaque ids)."""
    if not items:
        return 0
    crc = 0
    for it in items:
        crc = zlib.crc32(
            _PACK.pack(
                it.command,
                it.frame,
                0,
                it.autocontinue,
                it.mission_type,
                *it.params,
                it.x,
                it.y,
                it.z,
            ),
            crc,
        )
    return crc or 1
