"""MAVSDK as an independent vehicle: a server component configured as an autopilot running the
``MissionRawServer`` plugin (MAVSDK's own vehicle-side mission protocol), on loopback UDP.

    with MavsdkVehicle(sysid=3) as vehicle:
        link_url = vehicle.url            # "udpout:127.0.0.1:PORT" for our client
        ...
        vehicle.incoming                  # [(result name, [items...]), ...] as MAVSDK saw them

MAVSDK listens on ``udpin://127.0.0.1:PORT`` and answers whoever talks to it, so a ground station
connects with ``udpout``. The port is taken from the OS (bind to port 0, read it, close).
"""

from __future__ import annotations

import ctypes
import socket
import threading
from typing import Any

import mavsdk
from mavsdk import Configuration, Mavsdk
from mavsdk.cmavsdk_loader import _cmavsdk_lib
from mavsdk.plugins.mission_raw_server.mission_raw_server import MissionRawServer

from mission_export.items import MissionItem

__all__ = ["MavsdkVehicle", "free_udp_port", "quiet_mavsdk_logs", "to_mavsdk_items"]

_cmavsdk_lib.mavsdk_set_timeout_s.argtypes = [ctypes.c_void_p, ctypes.c_double]
_cmavsdk_lib.mavsdk_set_timeout_s.restype = None


def free_udp_port() -> int:
    """A UDP port on 127.0.0.1 that the OS just handed out (free at the time of the call)."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def quiet_mavsdk_logs() -> None:
    """Hide MAVSDK's debug and info lines (warnings and errors still print)."""
    mavsdk.log_subscribe(lambda level, message, file, line: level < mavsdk.LogLevel.WARN)


def to_mavsdk_items(items: list[MissionItem], module: Any) -> list[Any]:
    """Our items as MAVSDK ``MissionItem`` objects of ``module`` (mission_raw or the server)."""
    return [module.MissionItem(*it.fields()) for it in items]


class MavsdkVehicle:
    """A MAVSDK autopilot component (``sysid``, component 1) with MissionRawServer on UDP.

    Parameters
    ----------
    sysid : int
        MAVLink system id of the vehicle.
    port : int, optional
        UDP port to listen on (default: one from the OS).
    timeout_s : float, optional
        MAVSDK's protocol timeout (its default is 0.5 s), e.g. for its item re-requests.
    """

    def __init__(self, sysid: int = 1, port: int | None = None, timeout_s: float | None = None):
        quiet_mavsdk_logs()
        self.sysid = sysid
        self.port = port or free_udp_port()
        config = Configuration.create_manual(sysid, 1, True)
        self.mavsdk = Mavsdk(config)
        config.destroy()
        if timeout_s is not None:
            _cmavsdk_lib.mavsdk_set_timeout_s(self.mavsdk._handle, float(timeout_s))
        result = self.mavsdk.add_any_connection(f"udpin://127.0.0.1:{self.port}")
        if int(result) != 0:
            raise RuntimeError(f"MAVSDK could not listen on udp port {self.port}: {result!r}")
        self.server = MissionRawServer(self.mavsdk.server_component())
        self.incoming: list[tuple[str, list[Any]]] = []
        self.cleared: list[int] = []
        self.changed = threading.Event()
        self.server.subscribe_incoming_mission(self._on_mission)
        self.server.subscribe_clear_all(self._on_clear)

    def _on_mission(self, result: Any, plan: Any, _user: Any) -> None:
        self.incoming.append((result.name, list(plan.mission_items)))
        self.changed.set()

    def _on_clear(self, mission_type: int, _user: Any) -> None:
        self.cleared.append(int(mission_type))
        self.changed.set()

    @property
    def url(self) -> str:
        """Where a ground station connects (our URL spelling)."""
        return f"udpout:127.0.0.1:{self.port}"

    def close(self) -> None:
        """Stop MAVSDK (idempotent)."""
        self.mavsdk.destroy()

    def __enter__(self) -> MavsdkVehicle:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
