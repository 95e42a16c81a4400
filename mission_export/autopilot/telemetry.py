"""Telemetry the simulated vehicle sends: message builders and the stream schedule.

Every builder takes the vehicle and returns one pymavlink message from its current state.
Positions go out in the two MAVLink conventions ground stations read:

- GLOBAL_POSITION_INT: latitude/longitude degE7 and altitude (mm AMSL and mm above home) from
  the home :class:`~gcsplan.geodesy.LocalFrame`, velocity cm/s NED;
- LOCAL_POSITION_NED: metres NED relative to home, via :func:`gcsplan.geodesy.enu_to_ned`.

``time_boot_ms`` is the simulated time of the physics state, so a ground checker can time zone
entries and exits from the telemetry itself, whatever the link delays.

Rates are in simulated time (:class:`Streams`); a late loop sends once, never a burst.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

from gcsplan.geodesy import deg_to_e7, enu_to_ned

from ..link.mav import mavlink
from .flavours import FlightMode

if TYPE_CHECKING:
    from .vehicle import Vehicle

__all__ = ["BUILDERS", "STREAMABLE", "Streams"]

M = mavlink
_UINT16_MAX = 65535
_SENSORS = (
    M.MAV_SYS_STATUS_SENSOR_3D_GYRO
    | M.MAV_SYS_STATUS_SENSOR_3D_ACCEL
    | M.MAV_SYS_STATUS_SENSOR_3D_MAG
    | M.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
    | M.MAV_SYS_STATUS_SENSOR_GPS
    | M.MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL
    | M.MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION
    | M.MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL
    | M.MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL
    | M.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
    | M.MAV_SYS_STATUS_SENSOR_BATTERY
)
_AUTO_MODES = frozenset(
    {FlightMode.MISSION, FlightMode.TAKEOFF, FlightMode.LAND, FlightMode.RTL, FlightMode.HOLD}
)
_CAPABILITIES = (
    M.MAV_PROTOCOL_CAPABILITY_MISSION_FLOAT
    | M.MAV_PROTOCOL_CAPABILITY_MISSION_INT
    | M.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
    | M.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
    | M.MAV_PROTOCOL_CAPABILITY_MAVLINK2
    | M.MAV_PROTOCOL_CAPABILITY_MISSION_FENCE
    | M.MAV_PROTOCOL_CAPABILITY_MISSION_RALLY
)
SOFTWARE_VERSION = (0 << 24) | (1 << 16) | (0 << 8) | 0xFF  # 0.1.0, release


def heartbeat(v: Vehicle) -> object:
    """HEARTBEAT: quadrotor, the flavour's autopilot, base_mode flags and custom_mode."""
    base = M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | M.MAV_MODE_FLAG_STABILIZE_ENABLED
    if v.mode in _AUTO_MODES:
        base |= M.MAV_MODE_FLAG_AUTO_ENABLED | M.MAV_MODE_FLAG_GUIDED_ENABLED
    elif v.mode in (FlightMode.GUIDED, FlightMode.OFFBOARD):
        base |= M.MAV_MODE_FLAG_GUIDED_ENABLED
    if v.armed:
        base |= M.MAV_MODE_FLAG_SAFETY_ARMED
    state = M.MAV_STATE_ACTIVE if v.armed else M.MAV_STATE_STANDBY
    return M.MAVLink_heartbeat_message(
        M.MAV_TYPE_QUADROTOR, v.flavour.autopilot, base, v.flavour.custom_mode(v.mode), state, 3
    )


def sys_status(v: Vehicle) -> object:
    """SYS_STATUS: all sensors healthy, a battery draining with flight time."""
    remaining = max(0, round(100.0 - 100.0 * v.flight_time / v.params.endurance))
    drop = v.inbound_drop_rate()
    return M.MAVLink_sys_status_message(
        _SENSORS,
        _SENSORS,
        _SENSORS,
        150,
        16000 - 20 * (100 - remaining),
        1500 if v.armed else 50,
        remaining,
        int(drop * 10000),
        0,
        0,
        0,
        0,
        0,
    )


def global_position_int(v: Vehicle) -> object:
    """GLOBAL_POSITION_INT from the home frame: degE7, mm AMSL, mm above home, cm/s NED."""
    lat, lon, alt = v.geodetic()
    n, e, d = (float(c) for c in enu_to_ned(v.pm.velocity))
    return M.MAVLink_global_position_int_message(
        v.time_boot_ms(),
        int(deg_to_e7(lat)),
        int(deg_to_e7(lon)),
        round(alt * 1000),
        round(v.pm.position[2] * 1000),
        _cm(n),
        _cm(e),
        _cm(d),
        _heading_cdeg(v),
    )


def local_position_ned(v: Vehicle) -> object:
    """LOCAL_POSITION_NED: metres and m/s NED relative to home."""
    x, y, z = (float(c) for c in enu_to_ned(v.pm.position))
    vx, vy, vz = (float(c) for c in enu_to_ned(v.pm.velocity))
    return M.MAVLink_local_position_ned_message(v.time_boot_ms(), x, y, z, vx, vy, vz)


def gps_raw_int(v: Vehicle) -> object:
    """GPS_RAW_INT: a good 3-D fix at the vehicle's position."""
    lat, lon, alt = v.geodetic()
    vx, vy, _ = v.pm.velocity
    return M.MAVLink_gps_raw_int_message(
        int(v.time_boot_ms()) * 1000,
        M.GPS_FIX_TYPE_3D_FIX,
        int(deg_to_e7(lat)),
        int(deg_to_e7(lon)),
        round(alt * 1000),
        80,
        120,
        max(0, _cm(math.hypot(vx, vy))),
        _heading_cdeg(v),
        14,
    )


def home_position(v: Vehicle) -> object:
    """HOME_POSITION: the home frame's origin; local position (0, 0, 0)."""
    f = v.frame
    return M.MAVLink_home_position_message(
        int(deg_to_e7(f.lat)),
        int(deg_to_e7(f.lon)),
        round(f.alt * 1000),
        0.0,
        0.0,
        0.0,
        [1.0, 0.0, 0.0, 0.0],
        0.0,
        0.0,
        0.0,
        int(v.clock.time() * 1e6),
    )


def extended_sys_state(v: Vehicle) -> object:
    """EXTENDED_SYS_STATE: landed state (MAVSDK's in-air and landed detection read it)."""
    return M.MAVLink_extended_sys_state_message(M.MAV_VTOL_STATE_UNDEFINED, v.landed_state())


def system_time(v: Vehicle) -> object:
    """SYSTEM_TIME: the vehicle's UTC (its clock's POSIX time) and boot time."""
    return M.MAVLink_system_time_message(int(v.clock.time() * 1e6), v.time_boot_ms())


def mission_current(v: Vehicle) -> object:
    """MISSION_CURRENT: current item, total, mission state, whether in mission mode."""
    total = len(v.store.items())
    ex = v.executor
    return M.MAVLink_mission_current_message(
        ex.seq if total else 0,
        total if total else _UINT16_MAX,
        int(ex.mission_state),
        1 if v.mode == FlightMode.MISSION else 2,
    )


def autopilot_version(v: Vehicle) -> object:
    """AUTOPILOT_VERSION: capabilities (MISSION_INT, COMMAND_INT, MAVLink 2, fence, rally)."""
    return M.MAVLink_autopilot_version_message(
        _CAPABILITIES,
        SOFTWARE_VERSION,
        0,
        0,
        0,
        [0] * 8,
        [0] * 8,
        [0] * 8,
        0,
        0,
        v.sysid,
        [0] * 18,
    )


def _cm(value: float) -> int:
    return max(-32768, min(32767, round(value * 100)))


def _heading_cdeg(v: Vehicle) -> int:
    vx, vy, _ = v.pm.velocity
    if math.hypot(vx, vy) < 0.2:
        return _UINT16_MAX
    return round(math.degrees(math.atan2(vx, vy)) % 360.0 * 100) % 36000


#: Message id -> builder, for MAV_CMD_REQUEST_MESSAGE.
BUILDERS: dict[int, Callable[[Vehicle], object]] = {
    M.MAVLINK_MSG_ID_HEARTBEAT: heartbeat,
    M.MAVLINK_MSG_ID_SYS_STATUS: sys_status,
    M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: global_position_int,
    M.MAVLINK_MSG_ID_LOCAL_POSITION_NED: local_position_ned,
    M.MAVLINK_MSG_ID_GPS_RAW_INT: gps_raw_int,
    M.MAVLINK_MSG_ID_HOME_POSITION: home_position,
    M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: extended_sys_state,
    M.MAVLINK_MSG_ID_SYSTEM_TIME: system_time,
    M.MAVLINK_MSG_ID_MISSION_CURRENT: mission_current,
    M.MAVLINK_MSG_ID_AUTOPILOT_VERSION: autopilot_version,
}
#: Messages that may be streamed (and whose rate MAV_CMD_SET_MESSAGE_INTERVAL changes).
STREAMABLE = frozenset(BUILDERS) - {M.MAVLINK_MSG_ID_AUTOPILOT_VERSION}


@dataclass
class _Stream:
    interval: float
    next_due: float


class Streams:
    """Which messages go out periodically and when, in simulated seconds."""

    def __init__(self, rates: dict[int, float], now: float) -> None:
        self._streams: dict[int, _Stream] = {}
        for msg_id, hz in rates.items():
            self.set_rate(msg_id, hz, now)

    def set_rate(self, msg_id: int, hz: float, now: float) -> None:
        """Stream ``msg_id`` at ``hz`` (0 or less stops it)."""
        if hz <= 0:
            self._streams.pop(msg_id, None)
        else:
            self._streams[msg_id] = _Stream(1.0 / hz, now)

    def interval(self, msg_id: int) -> float | None:
        """Current interval of a stream in seconds, or None if not streamed."""
        s = self._streams.get(msg_id)
        return None if s is None else s.interval

    def due(self, now: float) -> list[int]:
        """Message ids due at ``now``, and reschedule them."""
        out = []
        for msg_id, s in self._streams.items():
            if now >= s.next_due:
                out.append(msg_id)
                s.next_due += s.interval
                if s.next_due <= now:  # the loop was late: skip, do not burst
                    s.next_due = now + s.interval
        return out

    def next_due(self) -> float | None:
        """Earliest due time, or None."""
        return min((s.next_due for s in self._streams.values()), default=None)
