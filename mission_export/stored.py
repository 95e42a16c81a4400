"""What autopilots keep of the mission items they are sent (their storage models).

PX4 stores MISSION_ITEM_INT fields as they arrive. ArduCopter's mission storage (AP_Mission)
packs each command into a few bytes: a NAV_WAYPOINT keeps its hold (param1) as whole seconds
in 16 bits and neither acceptance radius nor yaw (it uses its ``WPNAV_RADIUS``), NAV_TAKEOFF and
NAV_LAND keep param1 the same way, DO_CHANGE_SPEED keeps its speed type in 8 bits; what is not
kept reads back as 0. Altitudes are kept in centimetres. A verifier that compares the read-back
with what it sent must expect this, and a simulated vehicle can store the same way.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from .items import MavCmd, MissionItem

__all__ = ["ardupilot_stored"]


def _uint(value: float, bits: int) -> float:
    """A float param as an unsigned integer field returns it (C conversion: truncation)."""
    if not np.isfinite(value):
        return 0.0
    return float(min(max(int(value), 0), (1 << bits) - 1))


def ardupilot_stored(item: MissionItem) -> MissionItem:
    """What an ArduCopter vehicle reads back of ``item`` (positions and frames unchanged)."""
    cmd = item.command
    if cmd in (MavCmd.NAV_WAYPOINT, MavCmd.NAV_TAKEOFF, MavCmd.NAV_LAND):
        return replace(item, param1=_uint(item.param1, 16), param2=0.0, param3=0.0, param4=0.0)
    if cmd == MavCmd.DO_CHANGE_SPEED:
        return replace(item, param1=_uint(item.param1, 8), param4=0.0)
    return item
