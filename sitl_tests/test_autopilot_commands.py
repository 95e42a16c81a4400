"""Heartbeat, telemetry, modes, arming and commands of the simulated autopilot, over UDP."""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys

import numpy as np
import pytest

from gcsplan.geodesy import deg_to_e7
from mission_export.autopilot import VehicleParams
from mission_export.autopilot.commands import DEFAULT_COMMANDS
from mission_export.items import MavCmd, MissionItem
from mission_export.link.mav import mavlink as M
from mission_export.link.mav import mavutil
from sitl_tests.pymav_ground import Ground, running_vehicle

HOME = (60.16952, 24.95253, 15.0)
ARMED = M.MAV_MODE_FLAG_SAFETY_ARMED
R_EARTH = 6378137.0  # WGS84 semi-major axis, m
E2 = 0.00669438  # WGS84 first eccentricity squared


@pytest.mark.parametrize(
    ("flavour", "autopilot", "mode"),
    [
        ("px4", M.MAV_AUTOPILOT_PX4, "LOITER"),
        ("ardupilot", M.MAV_AUTOPILOT_ARDUPILOTMEGA, "LOITER"),
    ],
)
def test_heartbeat_identifies_the_flavour(flavour: str, autopilot: int, mode: str) -> None:
    """HEARTBEAT: quadrotor, the flavour's autopilot, custom mode on, a mode pymavlink names."""
    with running_vehicle(VehicleParams(flavour=flavour, sysid=3), speedup=5) as (_, g):
        hb = g.recv("HEARTBEAT", cond=lambda m: m.get_srcSystem() == 3)
        assert hb.type == M.MAV_TYPE_QUADROTOR and hb.autopilot == autopilot
        assert hb.base_mode & M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        assert not hb.base_mode & ARMED
        assert mavutil.mode_string_v10(hb) == mode
        assert hb.get_srcComponent() == 1


def test_request_message_home_and_version() -> None:
    """MAV_CMD_REQUEST_MESSAGE: ACK then HOME_POSITION / AUTOPILOT_VERSION; unknown: UNSUPPORTED."""
    with running_vehicle(VehicleParams(home=HOME)) as (_, g):
        ack = g.command(M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_HOME_POSITION)
        assert ack.result == M.MAV_RESULT_ACCEPTED
        home = g.recv("HOME_POSITION")
        assert (home.latitude, home.longitude) == (deg_to_e7(HOME[0]), deg_to_e7(HOME[1]))
        assert home.altitude == 15000
        ack = g.command(M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
        assert ack.result == M.MAV_RESULT_ACCEPTED
        ver = g.recv("AUTOPILOT_VERSION")
        assert ver.capabilities & M.MAV_PROTOCOL_CAPABILITY_MISSION_INT
        assert ver.capabilities & M.MAV_PROTOCOL_CAPABILITY_MAVLINK2
        assert g.command(M.MAV_CMD_REQUEST_MESSAGE, 9999).result == M.MAV_RESULT_UNSUPPORTED
        assert g.command(M.MAV_CMD_DO_SET_SERVO, 1, 1500).result == M.MAV_RESULT_UNSUPPORTED


def test_arming_rules() -> None:
    """PX4: mission mode without a mission is refused. ArduPilot: no arming in AUTO."""
    with running_vehicle(VehicleParams(flavour="px4")) as (_, g):
        ack = g.command(M.MAV_CMD_DO_SET_MODE, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 4, 4)
        assert ack.result == M.MAV_RESULT_DENIED
        assert g.recv("STATUSTEXT", cond=lambda m: "no mission" in m.text) is not None
    with running_vehicle(VehicleParams(flavour="ardupilot")) as (_, g):
        home = MissionItem.at(0, MavCmd.NAV_WAYPOINT, *HOME)
        g.upload([home, MissionItem.at(1, MavCmd.NAV_TAKEOFF, HOME[0], HOME[1], 10)])
        ack = g.command(M.MAV_CMD_DO_SET_MODE, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 3)
        assert ack.result == M.MAV_RESULT_ACCEPTED
        assert g.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == M.MAV_RESULT_DENIED
        assert g.recv("STATUSTEXT", cond=lambda m: "arming denied" in m.text) is not None
        # ArduCopter: MISSION_START needs an armed vehicle.
        assert g.command(M.MAV_CMD_MISSION_START, 0).result == M.MAV_RESULT_FAILED


def wait_for(g: Ground, kind: str, cond, timeout: float = 5.0):
    m = g.recv(kind, timeout, cond)
    assert m is not None, f"no {kind} matching within {timeout} s"
    return m


def test_takeoff_disarm_refused_land_autodisarm() -> None:
    """Takeoff command climbs (TAKEOFF then IN_AIR); disarm in the air is refused; LAND lands
    and the vehicle disarms itself."""
    with running_vehicle(VehicleParams(home=HOME), speedup=10) as (_, g):
        assert g.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == M.MAV_RESULT_ACCEPTED
        assert (
            g.command(M.MAV_CMD_NAV_TAKEOFF, *[0] * 6, HOME[2] + 8.0).result
            == M.MAV_RESULT_ACCEPTED
        )
        wait_for(g, "EXTENDED_SYS_STATE", lambda m: m.landed_state == M.MAV_LANDED_STATE_TAKEOFF)
        wait_for(g, "GLOBAL_POSITION_INT", lambda m: abs(m.relative_alt - 8000) < 300)
        wait_for(g, "EXTENDED_SYS_STATE", lambda m: m.landed_state == M.MAV_LANDED_STATE_IN_AIR)
        hb = wait_for(g, "HEARTBEAT", lambda m: m.get_srcSystem() == 1)
        assert mavutil.mode_string_v10(hb) == "LOITER"  # PX4 holds after takeoff
        assert g.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 0).result == M.MAV_RESULT_DENIED
        assert g.command(M.MAV_CMD_NAV_LAND).result == M.MAV_RESULT_ACCEPTED
        wait_for(g, "EXTENDED_SYS_STATE", lambda m: m.landed_state == M.MAV_LANDED_STATE_LANDING)
        wait_for(g, "HEARTBEAT", lambda m: not m.base_mode & ARMED, timeout=10)
        pos = g.recv("GLOBAL_POSITION_INT")
        assert abs(pos.relative_alt) < 50


def test_reposition_then_rtl() -> None:
    """DO_REPOSITION flies to a point; RTL comes back and lands at home."""
    with running_vehicle(VehicleParams(home=HOME, flavour="ardupilot"), speedup=20) as (_, g):
        g.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
        assert g.command(M.MAV_CMD_NAV_TAKEOFF, *[0] * 6, 10.0).result == M.MAV_RESULT_ACCEPTED
        wait_for(g, "GLOBAL_POSITION_INT", lambda m: m.relative_alt > 9500)
        lat = HOME[0] + 50.0 / 111_320.0
        ack = g.command(M.MAV_CMD_DO_REPOSITION, -1, 0, 0, math.nan, lat, HOME[1], HOME[2] + 10.0)
        assert ack.result == M.MAV_RESULT_ACCEPTED
        wait_for(g, "LOCAL_POSITION_NED", lambda m: abs(m.x - 50.0) < 1.0 and abs(m.vx) < 0.3, 10)
        assert g.command(M.MAV_CMD_NAV_RETURN_TO_LAUNCH).result == M.MAV_RESULT_ACCEPTED
        wait_for(g, "HEARTBEAT", lambda m: mavutil.mode_string_v10(m) == "RTL")
        wait_for(g, "HEARTBEAT", lambda m: not m.base_mode & ARMED, timeout=15)
        ned = g.recv("LOCAL_POSITION_NED")
        assert math.hypot(ned.x, ned.y) < 1.0 and abs(ned.z) < 0.05


def test_local_and_global_positions_agree() -> None:
    """LOCAL_POSITION_NED (m from home) matches GLOBAL_POSITION_INT's lat/lon offset from home."""
    with running_vehicle(VehicleParams(home=HOME, position_rate=20.0), speedup=20) as (_, g):
        g.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
        g.command(M.MAV_CMD_NAV_TAKEOFF, *[0] * 6, HOME[2] + 6.0)
        wait_for(g, "GLOBAL_POSITION_INT", lambda m: m.relative_alt > 5800)
        lat, lon = HOME[0] - 80.0 / 111_320.0, HOME[1] + 60.0 / 55_400.0
        g.command(M.MAV_CMD_DO_REPOSITION, -1, 0, 0, math.nan, lat, lon, HOME[2] + 6.0)
        gpi = wait_for(g, "GLOBAL_POSITION_INT", lambda m: abs(m.vx) + abs(m.vy) > 300)
        ned = wait_for(g, "LOCAL_POSITION_NED", lambda m: m.time_boot_ms == gpi.time_boot_ms)
        # Flat-earth offset from home with the WGS84 radii of curvature: a few cm over 100 m.
        phi = math.radians(HOME[0])
        w = 1 - E2 * math.sin(phi) ** 2
        north = math.radians(gpi.lat / 1e7 - HOME[0]) * R_EARTH * (1 - E2) / w**1.5
        east = math.radians(gpi.lon / 1e7 - HOME[1]) * R_EARTH * math.cos(phi) / w**0.5
        assert ned.x == pytest.approx(north, abs=0.1) and ned.y == pytest.approx(east, abs=0.1)
        assert -ned.z == pytest.approx(gpi.relative_alt / 1000, abs=0.01)
        assert (ned.vx, ned.vy) == pytest.approx((gpi.vx / 100, gpi.vy / 100), abs=0.01)


def test_set_message_interval() -> None:
    """SET_MESSAGE_INTERVAL to 2 Hz spaces GLOBAL_POSITION_INT 500 ms apart (time_boot_ms,
    averaged over 12 gaps so that a busy machine's loop jitter does not matter)."""
    with running_vehicle(speedup=4) as (_, g):
        ack = g.command(
            M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, 500_000
        )
        assert ack.result == M.MAV_RESULT_ACCEPTED
        g.recv("GLOBAL_POSITION_INT")
        g.drain()
        stamps = [g.recv("GLOBAL_POSITION_INT").time_boot_ms for _ in range(13)]
        mean_gap = (stamps[-1] - stamps[0]) / 12
        assert abs(mean_gap - 500) < 60, stamps


def test_cli_runs_until_interrupted(tmp_path) -> None:
    """`gcsplan autopilot` answers a ground station and exits 0 on Ctrl-C (SIGINT)."""
    cmd = [
        sys.executable,
        "-m",
        "gcsplan.cli",
        "autopilot",
        "--listen",
        "udpin:127.0.0.1:0",
        "--sysid",
        "7",
        "--flavour",
        "ardupilot",
        "--speedup",
        "5",
        "--quiet",
    ]
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    proc = subprocess.Popen(
        cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env, cwd=tmp_path
    )
    try:
        line = proc.stdout.readline()
        port = int(line.split("udpin:127.0.0.1:")[1].split(",")[0])
        g = Ground(port, target=7)
        hb = g.hello()
        assert hb.autopilot == M.MAV_AUTOPILOT_ARDUPILOTMEGA
        g.close()
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=10)
        assert proc.returncode == 0, err
        assert "stopped" in out and "Traceback" not in err
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def test_cli_bad_option_is_one_line(tmp_path) -> None:
    """A bad --home is one error line on stderr and exit status 2."""
    proc = subprocess.run(
        [sys.executable, "-m", "gcsplan.cli", "autopilot", "--home", "60.1,abc,3"],
        capture_output=True,
        text=True,
        timeout=30,
        cwd=tmp_path,
    )
    assert proc.returncode == 2
    assert proc.stderr.strip().count("\n") == 0 and "--home" in proc.stderr


def test_nan_params_and_garbage_never_stop_the_vehicle() -> None:
    """Every supported command with NaN params gets a COMMAND_ACK; random bytes are ignored;
    the vehicle keeps sending heartbeats."""
    with running_vehicle(speedup=5) as (_, g):
        for cmd in DEFAULT_COMMANDS:
            ack = g.command(cmd, *[math.nan] * 7)
            assert ack is not None, cmd
        rng = np.random.default_rng(0)
        for _ in range(50):
            g.conn.write(rng.integers(0, 256, int(rng.integers(1, 300)), dtype=np.uint8).tobytes())
        g.drain()
        assert g.recv("HEARTBEAT", 3.0) is not None
        assert g.command(M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_HOME_POSITION).result == 0


def test_command_int_reposition_in_relative_frame() -> None:
    """COMMAND_INT DO_REPOSITION with degE7 and a relative altitude flies there."""
    with running_vehicle(VehicleParams(home=HOME), speedup=20) as (_, g):
        g.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
        g.command(M.MAV_CMD_NAV_TAKEOFF, *[0] * 6, HOME[2] + 5.0)
        wait_for(g, "GLOBAL_POSITION_INT", lambda m: m.relative_alt > 4800)
        x, y = deg_to_e7(HOME[0] + 30.0 / 111_320.0), deg_to_e7(HOME[1])
        g.mav.command_int_send(
            1,
            1,
            M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
            M.MAV_CMD_DO_REPOSITION,
            0,
            0,
            -1,
            0,
            0,
            math.nan,
            x,
            y,
            12.0,
        )
        ack = g.recv("COMMAND_ACK", cond=lambda m: m.command == M.MAV_CMD_DO_REPOSITION)
        assert ack.result == M.MAV_RESULT_ACCEPTED
        ned = wait_for(
            g, "LOCAL_POSITION_NED", lambda m: abs(m.vx) + abs(m.vz) < 0.05 and m.x > 29, 10
        )
        assert ned.x == pytest.approx(30.0, abs=0.3) and ned.z == pytest.approx(-12.0, abs=0.1)


def test_inbound_filter_rejects_and_logs(caplog) -> None:
    """A packet refused by an inbound filter (the signing hook) is not acted on and is logged."""
    with running_vehicle(VehicleParams(sysid=4)) as (v, g):
        with v.lock:
            v.inbound_filters.append(
                lambda m: "not signed" if m.get_type() == "COMMAND_LONG" else None
            )
        with caplog.at_level("WARNING", logger="mission_export.autopilot.vehicle.4"):
            assert g.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1, timeout=0.5) is None
        assert any(
            "rejected COMMAND_LONG" in r.getMessage() and "not signed" in r.getMessage()
            for r in caplog.records
        )
        with v.lock:
            assert not v.armed and v.rejected >= 1
