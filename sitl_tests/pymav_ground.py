"""A bare pymavlink ground station on loopback, for wire-level tests of the simulated autopilot.

It speaks the protocol by hand (no retries unless a test asks for them), so tests can lose,
repeat or withhold messages on purpose and look at exactly what the vehicle answers.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from typing import Any

from mission_export.autopilot import Vehicle, VehicleParams, VehicleRunner
from mission_export.clock import Clock, ScaledClock
from mission_export.items import MissionItem
from mission_export.link.mav import mavlink, mavutil

__all__ = ["Ground", "running_vehicle"]

M = mavlink


class Ground:
    """A ground station (sysid 255, compid 190 by default) talking to one vehicle port."""

    def __init__(self, port: int, sysid: int = 255, compid: int = 190, target: int = 1) -> None:
        self.conn = mavutil.mavlink_connection(
            f"udpout:127.0.0.1:{port}", source_system=sysid, source_component=compid
        )
        self.mav = self.conn.mav
        self.target = target

    def close(self) -> None:
        """Close the socket."""
        self.conn.close()

    def heartbeat(self) -> None:
        """Send one GCS heartbeat (the vehicle learns our address from it)."""
        self.mav.heartbeat_send(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0)

    def hello(self, timeout: float = 5.0) -> Any:
        """Heartbeat until the vehicle's HEARTBEAT comes back; return it."""
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            self.heartbeat()
            hb = self.recv("HEARTBEAT", 0.3)
            if hb is not None and hb.get_srcSystem() == self.target:
                return hb
        raise TimeoutError("no HEARTBEAT from the vehicle")

    def recv(
        self,
        types: str | Sequence[str],
        timeout: float = 2.0,
        cond: Callable[[Any], bool] | None = None,
    ) -> Any:
        """The next message of ``types`` (and satisfying ``cond``) within ``timeout`` real s."""
        wanted = [types] if isinstance(types, str) else list(types)
        end = time.monotonic() + timeout
        while True:
            left = end - time.monotonic()
            if left <= 0:
                return None
            msg = self.conn.recv_match(type=wanted, blocking=True, timeout=left)
            if msg is not None and (cond is None or cond(msg)):
                return msg

    def drain(self) -> None:
        """Discard everything received so far."""
        while self.conn.recv_match(blocking=False) is not None:
            pass

    def send_item(self, it: MissionItem) -> None:
        """Send one MISSION_ITEM_INT."""
        self.mav.mission_item_int_send(
            self.target,
            1,
            it.seq,
            it.frame,
            it.command,
            it.current,
            it.autocontinue,
            *it.params,
            it.x,
            it.y,
            it.z,
            it.mission_type,
        )

    def upload(
        self, items: Sequence[MissionItem], mission_type: int = 0, timeout: float = 3.0
    ) -> int:
        """Upload by answering the vehicle's requests; return the MISSION_ACK result."""
        self.mav.mission_count_send(self.target, 1, len(items), mission_type)
        while True:
            msg = self.recv(["MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK"], timeout)
            if msg is None:
                raise TimeoutError("upload: no request or ACK from the vehicle")
            if getattr(msg, "mission_type", 0) != mission_type:
                continue
            if msg.get_type() == "MISSION_ACK":
                return int(msg.type)
            self.send_item(items[msg.seq])

    def download(self, mission_type: int = 0, timeout: float = 3.0) -> list[MissionItem]:
        """Download with MISSION_REQUEST_LIST / MISSION_REQUEST_INT."""
        from mission_export.autopilot.items_check import item_from_message

        self.mav.mission_request_list_send(self.target, 1, mission_type)
        count = self.recv("MISSION_COUNT", timeout)
        if count is None:
            raise TimeoutError("download: no MISSION_COUNT")
        items = []
        for seq in range(count.count):
            self.mav.mission_request_int_send(self.target, 1, seq, mission_type)
            msg = self.recv("MISSION_ITEM_INT", timeout, lambda m, s=seq: m.seq == s)
            if msg is None:
                raise TimeoutError(f"download: no item {seq}")
            items.append(item_from_message(msg))
        self.mav.mission_ack_send(self.target, 1, M.MAV_MISSION_ACCEPTED, mission_type)
        return items

    def command(self, command: int, *params: float, timeout: float = 2.0) -> Any:
        """COMMAND_LONG with up to 7 params; return its COMMAND_ACK (or None)."""
        p = [*params, *[0.0] * (7 - len(params))]
        self.mav.command_long_send(self.target, 1, command, 0, *p)
        return self.recv("COMMAND_ACK", timeout, lambda m: m.command == command)


@contextmanager
def running_vehicle(
    params: VehicleParams | None = None, speedup: float = 1.0, clock: Clock | None = None
) -> Iterator[tuple[Vehicle, Ground]]:
    """One vehicle on an OS-chosen loopback port, its runner, and a connected :class:`Ground`."""
    params = params or VehicleParams()
    vehicle = Vehicle(params, clock or ScaledClock(speedup))
    runner = VehicleRunner([vehicle]).start()
    ground = Ground(vehicle.port, target=params.sysid)
    try:
        ground.hello()
        yield vehicle, ground
    finally:
        ground.close()
        runner.stop()
        assert runner.error is None, f"vehicle loop died: {runner.error!r}"
