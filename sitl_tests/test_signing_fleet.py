"""MAVLink 2 signing end to end over UDP: with the key, upload and stream work; without it,
with another key, or replayed, commands are refused and nothing they ask for happens."""

from __future__ import annotations

import logging
import socket
import time
from collections.abc import Iterator
from dataclasses import replace
from typing import Any

import pytest

from gcsplan.errors import LinkError
from mission_export.autopilot import Fleet, FlightMode, VehicleParams, VehicleRunner
from mission_export.autopilot.vehicle import Vehicle
from mission_export.clock import ScaledClock
from mission_export.items import MavCmd, MissionItem
from mission_export.link.connection import ConnectionParams
from mission_export.link.fleet_upload import FleetUploadParams, VehiclePlan, upload_fleet
from mission_export.link.mav import mavlink as M
from mission_export.link.offboard import FleetStreamer, StreamParams
from mission_export.link.offboard_source import track_through
from mission_export.link.signing import Signer, SigningParams
from mission_export.link.transfer import TransferParams

KEY = bytes.fromhex("5e" * 16 + "a7" * 16)
OTHER = bytes.fromhex("11" * 32)
LAT, LON = 60.16952, 24.95253


def signed_fleet(count: int, speedup: float = 10.0) -> Fleet:
    params = VehicleParams(signing=SigningParams(KEY))
    return Fleet.launch(count, params, speedup=speedup)


def test_signed_upload_and_stream_work() -> None:
    """Vehicles with the key: a signed upload verifies, a signed stream flies the tracks, and
    the vehicles refused nothing (everything the ground sent was signed and fresh)."""
    fleet = signed_fleet(2)
    try:
        mission = (
            MissionItem.at(0, MavCmd.NAV_TAKEOFF, LAT, LON, 8.0),
            MissionItem.at(1, MavCmd.NAV_WAYPOINT, LAT + 4e-4, LON, 8.0),
            MissionItem.at(2, MavCmd.NAV_LAND, LAT, LON, 0.0),
        )
        plans = [VehiclePlan(f"uav {v.sysid}", v.sysid, v.url, mission) for v in fleet.vehicles]
        signed = FleetUploadParams(with_fence=False, signing=SigningParams(KEY))
        outcomes = upload_fleet(plans, signed, clock=fleet.clock)
        assert all(o.ok for o in outcomes), [o.line() for o in outcomes]
        for v in fleet.vehicles:
            with v.lock:
                assert [it.seq for it in v.store.items()] == [0, 1, 2]
        pts = [(0, 0, 0), (0, 0, -4), (10, 0, -4), (10, 0, 0)]
        tracks = [track_through(i + 1, pts, [3.0, 5.0, 3.0]) for i in range(2)]
        report = FleetStreamer(
            tracks, fleet.urls, StreamParams(), fleet.clock, signing=SigningParams(KEY)
        ).run()
        assert report.ok, report.lines()
        for v in fleet.vehicles:
            assert v.signer.rejected == 0 and v.signer.counts["ok"] > 100
            assert v.offboard.received > 100
    finally:
        fleet.stop()


def test_upload_without_the_key_fails_and_changes_nothing() -> None:
    """An unsigned or wrongly signed fleet upload is refused by keyed vehicles: it fails, says
    so (unsigned: with a hint to give the key), and the vehicles still hold no mission."""
    fleet = signed_fleet(1)
    try:
        mission = (
            MissionItem.at(0, MavCmd.NAV_TAKEOFF, LAT, LON, 8.0),
            MissionItem.at(1, MavCmd.NAV_LAND, LAT, LON, 0.0),
        )
        v = fleet.vehicles[0]
        plans = [VehiclePlan("uav 1", v.sysid, v.url, mission)]
        fast = FleetUploadParams(
            with_fence=False,
            transfer=TransferParams(timeout=0.3, retries=1, attempts=1),
            connection=ConnectionParams(heartbeat_timeout=2.0),
        )
        for signing in (None, SigningParams(OTHER)):
            outcomes = upload_fleet(plans, replace(fast, signing=signing), clock=fleet.clock)
            assert not outcomes[0].ok and outcomes[0].error
            assert ("--signing-key" in outcomes[0].error) == (signing is None)
            with v.lock:
                assert list(v.store.items()) == []
            assert v.signer.rejected > 0
    finally:
        fleet.stop()


def test_stream_with_another_key_cannot_connect() -> None:
    """A streamer with the wrong key hears no (verified) heartbeat and says why."""
    fleet = signed_fleet(1)
    try:
        tracks = [track_through(1, [(0, 0, 0), (0, 0, -4)], [3.0])]
        params = StreamParams()
        params = StreamParams(connection=type(params.connection)(heartbeat_timeout=1.0))
        streamer = FleetStreamer(
            tracks, fleet.urls, params, fleet.clock, signing=SigningParams(OTHER)
        )
        with pytest.raises(LinkError, match=r"no heartbeat .* \(signing is on"):
            streamer.run()
        with fleet.vehicles[0].lock:
            assert not fleet.vehicles[0].armed
    finally:
        fleet.stop()


class _Capture:
    def __init__(self) -> None:
        self.out: list[bytes] = []

    def write(self, buf: bytes) -> None:
        self.out.append(bytes(buf))


class RawGround:
    """A ground station on a bare UDP socket: builds packets (signed with ``key`` or not),
    sends raw bytes, and reads the vehicle's COMMAND_ACKs."""

    def __init__(self, port: int, key: bytes | None, link_id: int = 1) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(0.05)
        self.addr = ("127.0.0.1", port)
        self.enc = M.MAVLink(_Capture(), srcSystem=255, srcComponent=190)
        if key is not None:
            Signer(SigningParams(key, link_id)).install(self.enc, strict=True)
        self.dec = M.MAVLink(None)
        self.dec.robust_parsing = True

    def packet(self, msg: Any) -> bytes:
        self.enc.send(msg)
        return self.enc.file.out[-1]

    def command(self, cmd: int, *params: float) -> bytes:
        p = [*params, *[0.0] * (7 - len(params))]
        return self.packet(M.MAVLink_command_long_message(1, 1, cmd, 0, *p))

    def send(self, data: bytes) -> None:
        self.sock.sendto(data, self.addr)

    def acks(self, seconds: float) -> list[Any]:
        end, got = time.monotonic() + seconds, []
        while time.monotonic() < end:
            try:
                data = self.sock.recv(4096)
            except TimeoutError:
                continue
            got += [m for m in self.dec.parse_buffer(data) or [] if m.get_type() == "COMMAND_ACK"]
        return got

    def close(self) -> None:
        self.sock.close()


@pytest.fixture
def signed_vehicle() -> Iterator[Vehicle]:
    vehicle = Vehicle(VehicleParams(signing=SigningParams(KEY)), ScaledClock(5.0))
    runner = VehicleRunner([vehicle]).start()
    try:
        yield vehicle
    finally:
        runner.stop()
        assert runner.error is None


ARM = (M.MAV_CMD_COMPONENT_ARM_DISARM, 1.0)
LAND = (M.MAV_CMD_DO_SET_MODE, float(M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED), 4.0, 6.0)


def test_unsigned_and_wrong_key_commands_are_refused(
    signed_vehicle: Vehicle, caplog: pytest.LogCaptureFixture
) -> None:
    """Unsigned and wrong-key ARM and mode commands get no answer, change nothing, and are
    logged by the vehicle with the reason; the right key gets an ACK."""
    v = signed_vehicle
    caplog.set_level(logging.WARNING, logger=f"mission_export.autopilot.vehicle.{v.sysid}")
    for key, reason in ((None, "unsigned"), (OTHER, "bad signature")):
        g = RawGround(v.port, key)
        try:
            for cmd in (ARM, LAND):
                g.send(g.command(*cmd))
            assert g.acks(0.5) == []
            with v.lock:
                assert not v.armed and v.mode == FlightMode.HOLD
            assert f"rejected COMMAND_LONG from 255/190: {reason}" in caplog.text
        finally:
            g.close()
    good = RawGround(v.port, KEY)
    try:
        good.send(good.command(*ARM))
        acks = good.acks(1.0)
        assert [a.result for a in acks] == [M.MAV_RESULT_ACCEPTED]
        with v.lock:
            assert v.armed
    finally:
        good.close()


def test_replayed_commands_are_refused(
    signed_vehicle: Vehicle, caplog: pytest.LogCaptureFixture
) -> None:
    """A captured signed ARM, replayed after a disarm (from the same socket or another one),
    is refused as replayed: the vehicle stays disarmed."""
    v = signed_vehicle
    caplog.set_level(logging.WARNING, logger=f"mission_export.autopilot.vehicle.{v.sysid}")
    g = RawGround(v.port, KEY)
    other = RawGround(v.port, None)
    try:
        arm = g.command(*ARM)
        g.send(arm)
        assert [a.result for a in g.acks(1.0)] == [M.MAV_RESULT_ACCEPTED]
        g.send(g.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 0.0))
        assert [a.result for a in g.acks(1.0)] == [M.MAV_RESULT_ACCEPTED]
        with v.lock:
            assert not v.armed
        g.send(arm)  # the same bytes again
        other.send(arm)  # and from another address: the vehicle has one stream table
        assert g.acks(0.5) == [] and other.acks(0.2) == []
        with v.lock:
            assert not v.armed
        assert caplog.text.count("rejected COMMAND_LONG from 255/190: replayed") == 2
        assert v.signer.counts["replayed"] == 2
    finally:
        g.close()
        other.close()
