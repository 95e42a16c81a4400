"""MAVSDK as an independent ground station, for testing our simulated autopilot.

MAVSDK (the ``mavsdk`` package ships the C++ library behind a ctypes binding) has its own
implementation of the ground side of the mission protocol (``mission_raw``). These helpers
connect one MAVSDK instance to one of our vehicles over loopback UDP and convert between our
:class:`~mission_export.items.MissionItem` and MAVSDK's raw item.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any

from mavsdk import ComponentType, Configuration, Mavsdk
from mavsdk.plugins.action.action import Action
from mavsdk.plugins.mission_raw.mission_raw import MissionItem as RawItem
from mavsdk.plugins.mission_raw.mission_raw import MissionRaw

from mission_export.items import MissionItem

__all__ = ["MavsdkGround", "from_raw", "mavsdk_ground", "to_raw"]


def to_raw(item: MissionItem) -> RawItem:
    """Our item as a MAVSDK raw mission item (the same MISSION_ITEM_INT fields)."""
    return RawItem(*item.fields())


def from_raw(raw: Any) -> MissionItem:
    """A MAVSDK raw mission item as ours."""
    return MissionItem(
        seq=int(raw.seq),
        frame=int(raw.frame),
        command=int(raw.command),
        current=int(raw.current),
        autocontinue=int(raw.autocontinue),
        param1=float(raw.param1),
        param2=float(raw.param2),
        param3=float(raw.param3),
        param4=float(raw.param4),
        x=int(raw.x),
        y=int(raw.y),
        z=float(raw.z),
        mission_type=int(raw.mission_type),
    )


@dataclass
class MavsdkGround:
    """A MAVSDK ground station connected to one vehicle, with ``mission_raw`` and ``action``."""

    mavsdk: Any
    system: Any
    mission_raw: Any
    action: Any

    def upload(self, items: Sequence[MissionItem]) -> None:
        """Upload a mission with MAVSDK (raises MissionRawError on failure)."""
        self.mission_raw.upload_mission([to_raw(it) for it in items])

    def upload_fence(self, items: Sequence[MissionItem]) -> None:
        """Upload a geofence with MAVSDK."""
        self.mission_raw.upload_geofence([to_raw(it) for it in items])

    def download(self) -> list[MissionItem]:
        """Download the mission with MAVSDK."""
        return [from_raw(r) for r in self.mission_raw.download_mission()]

    def download_fence(self) -> list[MissionItem]:
        """Download the geofence with MAVSDK."""
        return [from_raw(r) for r in self.mission_raw.download_geofence()]

    def clear(self) -> None:
        """Clear the mission with MAVSDK."""
        self.mission_raw.clear_mission()


@contextmanager
def mavsdk_ground(port: int, timeout: float = 10.0) -> Iterator[MavsdkGround]:
    """Connect a MAVSDK ground station to the vehicle on 127.0.0.1:``port``; destroyed on exit."""
    config = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
    sdk = Mavsdk(config)
    try:
        sdk.add_any_connection(f"udpout://127.0.0.1:{port}")
        system = sdk.first_autopilot(timeout)
        if system is None:
            raise TimeoutError(f"MAVSDK saw no autopilot on 127.0.0.1:{port} within {timeout} s")
        yield MavsdkGround(sdk, system, MissionRaw(system), Action(system))
    finally:
        sdk.destroy()
        config.destroy()
