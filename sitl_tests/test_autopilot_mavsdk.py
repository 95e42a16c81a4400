"""MAVSDK's own mission client (``mission_raw``) against our simulated autopilot over UDP.

MAVSDK is an independent implementation of the ground side of the mission protocol and of the
PX4 / ArduPilot mode numbering, so these tests check our vehicle against someone else's reading
of the same standards: upload, download, clear, geofence, and a mission started by MAVSDK.
"""

from __future__ import annotations

import time
from dataclasses import replace

import pytest

from mission_export.autopilot import VehicleParams
from mission_export.items import MavCmd, MavFrame, MissionItem, MissionType
from sitl_tests.mavsdk_ground import mavsdk_ground
from sitl_tests.pymav_ground import running_vehicle

LAT, LON, ALT = 60.16952, 24.95253, 15.0
HOME_ITEM = MissionItem(0, MavFrame.GLOBAL, MavCmd.NAV_WAYPOINT, x=601695200, y=249525300, z=ALT)


def mission(flavour: str, n: int = 5) -> list[MissionItem]:
    """Takeoff, n waypoints (a hold on the last), land; ArduPilot gets home as item 0."""
    items = [MissionItem.at(0, MavCmd.NAV_TAKEOFF, LAT, LON, 10.0)]
    for i in range(1, n + 1):
        lat = LAT + 15 * i * 9e-6
        hold = 1.0 if i == n else 0.0
        items.append(
            MissionItem.at(
                i, MavCmd.NAV_WAYPOINT, lat, LON + 5 * i * 1.8e-5, 10.0, param1=hold, param2=2.0
            )
        )
    items.append(
        MissionItem(0, MavFrame.MISSION, MavCmd.DO_CHANGE_SPEED, param1=1, param2=6.0, param3=-1)
    )
    items.append(MissionItem.at(0, MavCmd.NAV_LAND, LAT, LON, 0.0))
    if flavour == "ardupilot":
        items = [HOME_ITEM, *items]
    # MAVSDK insists on exactly one current item, the first.
    return [replace(it, seq=i, current=int(i == 0)) for i, it in enumerate(items)]


def fence() -> list[MissionItem]:
    corners = [(0.0, 0.0), (0.002, 0.0), (0.002, 0.004), (0.0, 0.004)]
    return [
        replace(
            MissionItem.at(
                i,
                MavCmd.FENCE_POLYGON_VERTEX_INCLUSION,
                LAT - 0.001 + a,
                LON - 0.002 + b,
                0.0,
                frame=MavFrame.GLOBAL,
                param1=4,
            ),
            mission_type=MissionType.FENCE,
        )
        for i, (a, b) in enumerate(corners)
    ]


def no_current(items):
    return [replace(it, current=0) for it in items]


@pytest.mark.parametrize("flavour", ["px4", "ardupilot"])
def test_mavsdk_upload_download_clear(flavour: str) -> None:
    """MAVSDK uploads, downloads the same items back, and clears; the vehicle agrees."""
    with running_vehicle(VehicleParams(flavour=flavour)) as (v, g):
        with mavsdk_ground(v.port) as sdk:
            items = mission(flavour)
            sdk.upload(items)
            with v.lock:
                assert no_current(list(v.store.items())) == no_current(items)
            assert no_current(sdk.download()) == no_current(items)
            assert no_current(g.download()) == no_current(items)
            sdk.clear()
            with v.lock:
                left = list(v.store.items())
                has_mission = v.executor.has_mission()
            # MAVSDK clears ArduPilot by uploading one placeholder item 0 (home's slot).
            assert not has_mission and len(left) == (1 if flavour == "ardupilot" else 0)


@pytest.mark.parametrize("flavour", ["px4", "ardupilot"])
def test_mavsdk_geofence_beside_mission(flavour: str) -> None:
    """A geofence uploaded by MAVSDK lands in the fence list and downloads intact."""
    with running_vehicle(VehicleParams(flavour=flavour)) as (v, _):
        with mavsdk_ground(v.port) as sdk:
            items = mission(flavour, 3)
            sdk.upload(items)
            sdk.upload_fence(fence())
            assert sdk.download_fence() == fence()
            assert no_current(sdk.download()) == no_current(items)
            with v.lock:
                assert list(v.store.items(MissionType.FENCE)) == fence()


def test_mavsdk_reupload_replaces() -> None:
    """A second, shorter MAVSDK upload replaces the first completely."""
    with running_vehicle(VehicleParams(flavour="px4")) as (v, _):
        with mavsdk_ground(v.port) as sdk:
            sdk.upload(mission("px4", 8))
            short = mission("px4", 2)
            sdk.upload(short)
            assert no_current(sdk.download()) == no_current(short)


@pytest.mark.parametrize("flavour", ["px4", "ardupilot"])
def test_mavsdk_flies_the_mission(flavour: str) -> None:
    """MAVSDK arms and starts the mission (its own mode numbering); it reports it finished."""
    with running_vehicle(VehicleParams(flavour=flavour), speedup=10) as (v, _):
        with mavsdk_ground(v.port) as sdk:
            items = mission(flavour, 3)
            sdk.upload(items)
            sdk.action.arm()
            sdk.mission_raw.start_mission()
            end = time.monotonic() + 20
            while time.monotonic() < end and not sdk.mission_raw.is_mission_finished():
                time.sleep(0.1)
            assert sdk.mission_raw.is_mission_finished()
            progress = sdk.mission_raw.mission_progress()
            assert progress.current == progress.total == len(items)
            with v.lock:
                assert v.pm.position[2] == 0.0
