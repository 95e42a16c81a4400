"""A fleet of simulated vehicles in one process on one clock, each a separate UDP peer."""

from __future__ import annotations

import socket
import time

import pytest

from gcsplan.errors import LinkError, ParameterError
from mission_export.autopilot import Fleet, VehicleParams
from mission_export.items import MavCmd, MissionItem
from mission_export.link.mav import mavlink as M
from sitl_tests.pymav_ground import Ground

LAT, LON = 60.16952, 24.95253


def mission() -> list[MissionItem]:
    return [
        MissionItem.at(0, MavCmd.NAV_TAKEOFF, LAT, LON, 8.0),
        MissionItem.at(1, MavCmd.NAV_WAYPOINT, LAT + 5e-4, LON, 8.0, param1=2.0),
        MissionItem.at(2, MavCmd.NAV_LAND, LAT, LON, 0.0),
    ]


def test_fleet_flies_in_step_on_one_clock() -> None:
    """Three vehicles on OS-chosen ports fly the same mission started together: each item is
    reached at the same simulated time after each vehicle's start, and the starts are close."""
    with Fleet.launch(3, speedup=20) as fleet:
        assert len(set(fleet.ports)) == 3
        vehicles = fleet.vehicles
        grounds = [Ground(v.port, target=v.sysid) for v in vehicles]
        try:
            for g in grounds:
                assert g.hello().get_srcSystem() == g.target
                assert g.upload(mission()) == M.MAV_MISSION_ACCEPTED
                assert g.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == M.MAV_RESULT_ACCEPTED
            real0 = time.monotonic()
            for g in grounds:
                g.mav.command_long_send(
                    g.target, 1, M.MAV_CMD_MISSION_START, 0, 0, 0, 0, 0, 0, 0, 0
                )
            spread_real = time.monotonic() - real0
            # Read all three in turn: an unread loopback socket overflows at this speedup.
            done: set[int] = set()
            end = time.monotonic() + 15
            while len(done) < 3 and time.monotonic() < end:
                for g in grounds:
                    m = g.recv("MISSION_ITEM_REACHED", 0.02)
                    if m is not None and m.seq == 2:
                        done.add(g.target)
            assert done == {1, 2, 3}
        finally:
            for g in grounds:
                g.close()
        timelines = []
        for v in vehicles:
            with v.lock:
                events = list(v.events)
            start = next(t for t, kind, value in events if kind == "mode" and value == "MISSION")
            reached = [t - start for t, kind, _ in events if kind == "reached"]
            timelines.append((start, reached))
        first = timelines[0][1]
        assert len(first) == 3
        for _, reached in timelines[1:]:
            assert reached == pytest.approx(first, abs=0.11)  # same physics, same clock
        starts = [s for s, _ in timelines]
        # Started by three datagrams sent within spread_real seconds: the simulated starts
        # differ by at most that (times the speedup) plus the loop's slack.
        assert max(starts) - min(starts) <= 20 * (spread_real + 0.1)


def test_fleet_consecutive_ports() -> None:
    """With a base port, vehicle i listens on base + i."""
    for _ in range(20):
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        s.bind(("127.0.0.1", 0))
        base = s.getsockname()[1]
        s.close()
        if base > 65000:
            continue
        try:
            fleet = Fleet.launch(3, base_port=base)
        except LinkError:
            continue  # someone else holds one of the ports: try another range
        try:
            assert fleet.ports == [base, base + 1, base + 2]
            assert [v.sysid for v in fleet.vehicles] == [1, 2, 3]
        finally:
            fleet.stop()
        return
    pytest.skip("no free run of three consecutive ports found")


def test_fleet_errors() -> None:
    """Duplicate sysids and impossible numbering are refused with a ParameterError."""
    with pytest.raises(ParameterError, match="distinct"):
        Fleet([VehicleParams(sysid=2), VehicleParams(sysid=2)])
    with pytest.raises(ParameterError, match="sysid"):
        Fleet.launch(3, first_sysid=254)
