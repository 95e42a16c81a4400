"""What the streamer puts on the wire, and the ground's mode tables against the vehicle's."""

from __future__ import annotations

from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest

from gcsplan.errors import ParameterError
from mission_export.autopilot.flavours import FlightMode, get_flavour
from mission_export.link.mav import mavlink as M
from mission_export.link.offboard import TYPE_MASK, FleetStreamer, StreamParams
from mission_export.link.offboard_report import StreamReport, VehicleOutcome
from mission_export.link.offboard_session import ARDUPILOT_GROUND, PX4_GROUND, ground_flavour
from mission_export.link.offboard_source import track_through


def test_type_mask_bit_by_bit() -> None:
    """Position, velocity, acceleration and yaw used (bits 0-8, 10 clear), accelerations not
    forces (bit 9 clear), yaw rate ignored (bit 11 set): 0x0800."""
    assert TYPE_MASK == 0x0800
    for bit in (*range(9), 9, 10):
        assert not TYPE_MASK & (1 << bit), bit
    assert TYPE_MASK & (1 << 11)
    assert M.POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE == 1 << 11


@pytest.mark.parametrize(
    ("ground", "flavour", "modes"),
    [
        (PX4_GROUND, "px4", {"offboard": FlightMode.OFFBOARD, "hold": FlightMode.HOLD}),
        (ARDUPILOT_GROUND, "ardupilot", {"offboard": FlightMode.GUIDED, "hold": FlightMode.HOLD}),
    ],
)
def test_ground_mode_table_matches_the_simulated_autopilot(
    ground: Any, flavour: str, modes: dict[str, FlightMode]
) -> None:
    """The ground's DO_SET_MODE parameters are read by the vehicle as the intended mode, and
    the vehicle's HEARTBEAT custom_mode is recognised by the ground (two tables written apart)."""
    vehicle = get_flavour(flavour)
    cases = {**modes, "land": FlightMode.LAND}
    for attr, mode in cases.items():
        p2, p3 = getattr(ground, attr)
        assert vehicle.mode_from_command(M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, p2, p3) == mode
        assert ground.mode_of(vehicle.custom_mode(mode)) == (p2, p3)
    assert ground.is_offboard(vehicle.custom_mode(FlightMode.OFFBOARD))
    assert not ground.is_offboard(vehicle.custom_mode(FlightMode.HOLD))
    assert ground.mode_name(vehicle.custom_mode(FlightMode.LAND)) == "LAND"


def test_ground_flavour_from_heartbeat_autopilot() -> None:
    """MAV_AUTOPILOT_ARDUPILOTMEGA picks the ArduPilot table; anything else PX4's."""
    assert ground_flavour(M.MAV_AUTOPILOT_ARDUPILOTMEGA) is ARDUPILOT_GROUND
    assert ground_flavour(M.MAV_AUTOPILOT_PX4) is PX4_GROUND


class _Sink:
    def __init__(self) -> None:
        self.mav = M.MAVLink(self, srcSystem=255, srcComponent=190)
        self.parser = M.MAVLink(None)
        self.got: list[Any] = []

    def write(self, buf: bytes) -> None:
        self.got.extend(self.parser.parse_buffer(bytes(buf)) or [])

    def send(self, msg: Any) -> None:
        self.mav.send(msg)


def test_takeoff_floor_holds_rows_at_its_height_until_the_track_gets_there() -> None:
    """After a takeoff to 0.6 m (floor), rows below that height before the track reaches it
    are held there with the track's velocity and acceleration; the rest are the track's."""
    from mission_export.link.offboard_session import VehicleSession

    track = track_through(1, [(0, 0, 0), (0, 0, 0), (0, 0, -10)], [2.0, 5.0])
    session = VehicleSession.__new__(VehicleSession)
    session.__dict__.update(
        track=track,
        hold_row=None,
        _first=track.rows([track.start])[0].tolist(),
        _block=None,
        _rows=[],
        floor=None,
    )
    at, down = session.liftoff(0.6)
    assert down == -0.6 and 2.0 < at < 7.0
    assert -track.rows([at])[0][2] >= 0.6 > -track.rows([at - 0.05])[0][2]
    session.floor = (down, at)
    rate = 20.0
    for k in range(0, 160):
        got = session.row(k, 0, rate)
        want = track.rows([k / rate])[0].tolist()
        if k / rate < at:
            want[2] = min(want[2], -0.6)  # NED: no lower than 0.6 m up
        assert got == want, k
    assert sum(session.row(k, 0, rate)[2] == -0.6 for k in range(160)) >= 50
    assert session.row(0, None, rate)[2] == -0.6  # before t = 0 too


def test_setpoint_messages_carry_the_track_at_mission_time() -> None:
    """Each tick sends SET_POSITION_TARGET_LOCAL_NED in MAV_FRAME_LOCAL_NED with the type
    mask, addressed to the vehicle, holding the track's row at (k - k0) / rate (float32),
    and time_boot_ms that grows with the clock."""
    from mission_export.clock import VirtualClock
    from mission_export.link.offboard_session import VehicleSession

    clock = VirtualClock()
    track = track_through(3, [(0, 0, 0), (20, -10, -15)], [8.0], sysid=5)
    sink = _Sink()
    streamer = FleetStreamer([track], ["udpout:127.0.0.1:9"], StreamParams(rate=25.0), clock)
    session = VehicleSession.__new__(VehicleSession)
    session.__dict__.update(
        track=track,
        connection=sink,
        info=SimpleNamespace(compid=1),
        streaming=True,
        hold_row=None,
        sent=0,
        _first=track.rows([track.start])[0].tolist(),
        _block=None,
        _rows=[],
        floor=None,
    )
    streamer.sessions = [session]
    streamer.k0 = 100
    for k in (90, 100, 150, 275):
        clock.advance(0.04)
        streamer._tick(k)
    msgs = sink.got
    assert [m.get_type() for m in msgs] == ["SET_POSITION_TARGET_LOCAL_NED"] * 4
    for m, k in zip(msgs, (90, 100, 150, 275), strict=True):
        assert (m.target_system, m.target_component) == (5, 1)
        assert m.coordinate_frame == M.MAV_FRAME_LOCAL_NED and m.type_mask == TYPE_MASK
        row = track.rows([max((k - 100) / 25.0, 0.0)])[0]
        got = [m.x, m.y, m.z, m.vx, m.vy, m.vz, m.afx, m.afy, m.afz, m.yaw]
        np.testing.assert_allclose(got, row.astype(np.float32), rtol=1e-6, atol=1e-6)
    boots = [m.time_boot_ms for m in msgs]
    assert boots == sorted(boots) and boots[-1] - boots[0] == 120
    assert session.sent == 4


@pytest.mark.parametrize(
    ("field", "value", "pattern"),
    [
        ("rate", 0.0, "rate"),
        ("heartbeat_timeout", -1.0, "heartbeat_timeout"),
        ("prestream", -0.1, "prestream"),
        ("on_loss", "panic", "--on-loss"),
        ("command_retries", -1, "command_retries"),
    ],
)
def test_stream_params_are_checked(field: str, value: Any, pattern: str) -> None:
    """Each bad parameter is refused with its name."""
    with pytest.raises(ParameterError, match=pattern):
        StreamParams(**{field: value})


def test_streamer_refuses_mismatched_inputs() -> None:
    """URLs must match the tracks one to one, and one sysid cannot fly two tracks on a URL."""
    a = track_through(1, [(0, 0, 0), (1, 0, 0)], [1.0])
    b = track_through(2, [(0, 0, 0), (1, 0, 0)], [1.0], sysid=1)
    with pytest.raises(ParameterError, match="2 connection URLs for 1 UAVs"):
        FleetStreamer([a], ["udpout:127.0.0.1:9", "udpout:127.0.0.1:10"])
    with pytest.raises(ParameterError, match="both use sysid 1"):
        FleetStreamer([a, b], ["udpout:127.0.0.1:9"] * 2)


def test_report_verdict_and_lines() -> None:
    """ok only when every vehicle is done and none was lost; lines name the losses."""
    done = VehicleOutcome("uav 1", 1, "u", "done", None, ("landed and disarmed (t=+9.0 s)",), 9)
    lost = VehicleOutcome("uav 2", 2, "u", "holding", "no heartbeat for 3.1 s", (), 5)
    assert StreamReport([done]).ok
    report = StreamReport([done, lost], held_all="uav 2 lost")
    assert not report.ok
    text = "\n".join(report.lines())
    assert "uav 2 sysid 2: holding (5 setpoints); LOST: no heartbeat for 3.1 s" in text
    assert "HOLD-ALL" in text and "1 of 2 vehicles" in text
