"""A whole hand-made mission flown on a simulated vehicle over UDP, fast-forwarded.

Upload with pymavlink, arm, start, and watch MISSION_ITEM_REACHED, EXTENDED_SYS_STATE and
HEARTBEAT: items in order, reach times against a textbook point-mass estimate (trapezoidal
speed profiles from the vehicle's limits), landed and disarmed at the end.
"""

from __future__ import annotations

import math
import time
from dataclasses import replace

import pytest

from gcsplan.geodesy import LocalFrame
from mission_export.autopilot import VehicleParams
from mission_export.clock import ScaledClock
from mission_export.items import MavCmd, MavFrame, MissionItem
from mission_export.link.mav import mavlink as M
from sitl_tests.pymav_ground import running_vehicle

SPEEDUP = 25.0
HOME = (60.16952, 24.95253, 15.0)
FRAME = LocalFrame(*HOME)
A_H, A_Z, V_UP, V_DOWN, LAND_V, SLOW_ALT = 3.0, 2.0, 3.0, 2.0, 0.7, 5.0  # vehicle defaults


def trapezoid(d: float, v: float, a: float) -> float:
    """Rest-to-rest time over distance d at cruise v, acceleration a."""
    return d / v + v / a if d >= v * v / a else 2.0 * math.sqrt(d / a)


def at(seq: int, cmd: int, east: float, north: float, alt: float, **kw: float) -> MissionItem:
    lat, lon, _ = FRAME.to_geodetic([east, north, 0.0])
    return MissionItem.at(seq, cmd, float(lat), float(lon), alt, **kw)


def speed(seq: int, v: float) -> MissionItem:
    return MissionItem(seq, MavFrame.MISSION, MavCmd.DO_CHANGE_SPEED, param1=1, param2=v, param3=-1)


def hand_mission() -> tuple[list[MissionItem], dict[int, float]]:
    """Takeoff, legs with speeds and holds, a pass-through, a delay, land; and expected times."""
    items = [
        at(0, MavCmd.NAV_TAKEOFF, 0, 0, 12),
        speed(1, 8.0),
        at(2, MavCmd.NAV_WAYPOINT, 0, 120, 12, param1=2.0),  # 120 m north, hold 2 s
        speed(3, 5.0),
        at(4, MavCmd.NAV_WAYPOINT, 60, 120, 12, param2=2.0),  # pass through (straight on)
        at(5, MavCmd.NAV_WAYPOINT, 100, 120, 12, param1=1.0),  # 40 m further, hold 1 s
        MissionItem(6, MavFrame.MISSION, MavCmd.NAV_DELAY, param1=3.0),
        at(7, MavCmd.NAV_LAND, 0, 0, 0),
    ]
    t = {0: trapezoid(12, V_UP, A_Z)}
    t[2] = t[0] + trapezoid(120, 8.0, A_H)
    # 2 -> 5 is one straight 100 m leg at 5 m/s; item 4 is passed 2 m before its point.
    t[4] = t[2] + 2.0 + 5.0 / (2 * A_H) + (60 - 2.0) / 5.0
    t[5] = t[2] + 2.0 + trapezoid(100, 5.0, A_H)
    t[6] = t[5] + 1.0
    back = math.hypot(100, 120)
    fast, slow = 12 - SLOW_ALT, SLOW_ALT
    descent = fast / V_DOWN + slow / LAND_V
    t[7] = t[6] + 3.0 + trapezoid(back, 5.0, A_H) + descent
    return items, t


def fly(flavour: str) -> None:
    items, expected = hand_mission()
    first = 0
    if flavour == "ardupilot":  # item 0 is home, the mission proper starts at 1
        home = MissionItem(
            0, MavFrame.GLOBAL, MavCmd.NAV_WAYPOINT, current=1, x=601695200, y=249525300, z=HOME[2]
        )
        items = [home, *(replace(it, seq=it.seq + 1) for it in items)]
        expected = {k + 1: v for k, v in expected.items()}
        first = 1
    clock = ScaledClock(SPEEDUP)
    params = VehicleParams(flavour=flavour, home=HOME, position_rate=10.0)
    with running_vehicle(params, clock=clock) as (_, g):
        assert g.upload(items) == M.MAV_MISSION_ACCEPTED
        assert g.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == M.MAV_RESULT_ACCEPTED
        g.drain()
        # Times come from the vehicle's own clock: each event is bracketed by the time_boot_ms
        # of the position messages received just before and just after it, so a busy test
        # machine (late packets, a vehicle loop catching up in bursts) cannot skew them.
        g.mav.command_long_send(1, 1, M.MAV_CMD_MISSION_START, 0, first, 0, 0, 0, 0, 0, 0)
        stamps: list[float] = []  # time_boot_ms of every GLOBAL_POSITION_INT, in order, s
        at_index: dict[object, int] = {}  # event -> number of position messages before it
        order: list[int] = []
        last_pos = last_state = None
        end = time.monotonic() + 200 / SPEEDUP + 10
        kinds = [
            "MISSION_ITEM_REACHED",
            "HEARTBEAT",
            "EXTENDED_SYS_STATE",
            "GLOBAL_POSITION_INT",
            "COMMAND_ACK",
        ]
        while time.monotonic() < end and "disarmed" not in at_index:
            m = g.recv(kinds, 1.0)
            if m is None:
                continue
            kind = m.get_type()
            if kind == "GLOBAL_POSITION_INT":
                last_pos = m
                stamps.append(m.time_boot_ms / 1000.0)
            elif kind == "COMMAND_ACK" and m.command == M.MAV_CMD_MISSION_START:
                assert m.result == M.MAV_RESULT_ACCEPTED
                at_index["start"] = len(stamps)
            elif "start" not in at_index:
                continue
            elif kind == "MISSION_ITEM_REACHED":
                order.append(m.seq)
                at_index.setdefault(m.seq, len(stamps))
            elif kind == "HEARTBEAT" and order and not m.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED:
                at_index.setdefault("disarmed", len(stamps))
            elif kind == "EXTENDED_SYS_STATE":
                last_state = m.landed_state
        stamps.append(g.recv("GLOBAL_POSITION_INT").time_boot_ms / 1000.0)  # closes the last

        def bracket(event: object) -> tuple[float, float]:
            k = at_index[event]
            return (stamps[k - 1] if k else 0.0, stamps[min(k, len(stamps) - 1)])

        assert order == sorted(expected), order
        s_lo, s_hi = bracket("start")
        for seq, t in expected.items():
            r_lo, r_hi = bracket(seq)
            assert r_lo - s_hi - 1.0 <= t <= r_hi - s_lo + 1.0, (seq, t, (r_lo - s_hi, r_hi - s_lo))
        assert "disarmed" in at_index and bracket("disarmed")[1] >= bracket(max(expected))[0]
        assert last_state == M.MAV_LANDED_STATE_ON_GROUND
        north, east, _ = FRAME.to_enu(last_pos.lat / 1e7, last_pos.lon / 1e7, HOME[2])[[1, 0, 2]]
        assert math.hypot(north, east) < 1.0 and abs(last_pos.relative_alt) < 100


@pytest.mark.parametrize("flavour", ["px4", "ardupilot"])
def test_whole_mission_flies_on_time(flavour: str) -> None:
    """The hand-made mission flies in order, on the kinematic timetable (±1 s), lands, disarms."""
    fly(flavour)
