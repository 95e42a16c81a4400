"""Connection URLs, vehicle discovery, message routing and timeouts over loopback UDP."""

from __future__ import annotations

import pytest

from gcsplan.errors import ParameterError
from mission_export.clock import ScaledClock
from mission_export.link.connection import ConnectionParams, MavConnection, parse_url
from mission_export.link.mav import mavlink, mavutil
from mission_export.link.results import HeartbeatTimeout


@pytest.mark.parametrize(
    ("url", "expected"),
    [
        ("udpout:127.0.0.1:14540", ("udpout", "127.0.0.1", 14540)),
        ("udpin://0.0.0.0:14550", ("udpin", "0.0.0.0", 14550)),
        ("tcp:localhost:5760", ("tcp", "localhost", 5760)),
        (" tcpin:127.0.0.1:1 ", ("tcpin", "127.0.0.1", 1)),
    ],
)
def test_parse_good_urls(url, expected):
    """Valid URLs give scheme, host and port; the MAVSDK '//' spelling is accepted."""
    ep = parse_url(url)
    assert (ep.scheme, ep.host, ep.port) == expected
    assert parse_url(ep.url) == ep


@pytest.mark.parametrize(
    ("url", "pattern"),
    [
        ("udpot:127.0.0.1:14540", "unknown scheme 'udpot' \\(did you mean 'udpout'\\?\\)"),
        ("127.0.0.1:14540", "unknown scheme '127.0.0.1'"),
        ("udpout", "expected SCHEME:HOST:PORT"),
        ("udpout:14540", "expected udpout:HOST:PORT"),
        ("udpout:127.0.0.1:port", "port 'port' is not a number"),
        ("udpout:127.0.0.1:70000", "port 70000 is out of range"),
    ],
)
def test_parse_bad_urls(url, pattern):
    """Bad URLs raise ParameterError quoting the URL and what is wrong."""
    with pytest.raises(ParameterError, match=pattern) as info:
        parse_url(url)
    assert repr(url) in str(info.value)


def test_port_offset_per_vehicle():
    """--connect-base gives vehicle k the base port plus k; past 65535 is an error."""
    base = parse_url("udpout:127.0.0.1:14540")
    assert base.with_port_offset(3).url == "udpout:127.0.0.1:14543"
    with pytest.raises(ParameterError, match="out of range"):
        parse_url("udpout:127.0.0.1:65535").with_port_offset(1)


@pytest.fixture
def vehicle():
    """A bare pymavlink 'vehicle' (sysid 5) listening on a port the OS chose."""
    f = mavutil.mavlink_connection("udpin:127.0.0.1:0", source_system=5, source_component=1)
    f.port_number = f.port.getsockname()[1]
    yield f
    f.close()


def test_gcs_heartbeat_discovery_and_target_filter(vehicle):
    """We send GCS heartbeats as 255/190, hear the vehicle, and drop messages for other GCSs."""
    with MavConnection(
        f"udpout:127.0.0.1:{vehicle.port_number}", ConnectionParams(heartbeat_rate=20)
    ) as conn:
        hb = vehicle.recv_match(type="HEARTBEAT", blocking=True, timeout=5)
        assert hb is not None and hb.type == mavlink.MAV_TYPE_GCS
        assert (hb.get_srcSystem(), hb.get_srcComponent()) == (255, 190)
        vehicle.mav.heartbeat_send(mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_PX4, 0, 0, 4)
        info = conn.wait_vehicle(timeout=5)
        assert (info.sysid, info.compid, info.autopilot) == (5, 1, mavlink.MAV_AUTOPILOT_PX4)
        link = conn.vehicle(5)
        vehicle.mav.mission_ack_send(42, 190, 0, 0)  # for another ground station
        vehicle.mav.mission_ack_send(255, 190, 4, 1)  # for us
        got = None
        while got is None or got.get_type() == "HEARTBEAT":
            got = link.recv(5.0)
            assert got is not None
        assert got.get_type() == "MISSION_ACK" and (got.type, got.mission_type) == (4, 1)


def test_heartbeat_timeout_names_url(vehicle):
    """Without a vehicle heartbeat, wait_vehicle raises HeartbeatTimeout naming the URL."""
    url = f"udpout:127.0.0.1:{vehicle.port_number}"
    with MavConnection(url, ConnectionParams(heartbeat_timeout=0.2)) as conn:
        with pytest.raises(
            HeartbeatTimeout, match=f"{url}: no heartbeat from vehicle sysid 9 within 0.2 s"
        ):
            conn.wait_vehicle(sysid=9)


def test_gcs_heartbeats_do_not_count_as_vehicles(vehicle):
    """A GCS heartbeat from the other end is not mistaken for a vehicle."""
    with MavConnection(
        f"udpout:127.0.0.1:{vehicle.port_number}", ConnectionParams(heartbeat_rate=20)
    ) as conn:
        assert vehicle.recv_match(type="HEARTBEAT", blocking=True, timeout=5) is not None
        vehicle.mav.heartbeat_send(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 4)
        with pytest.raises(HeartbeatTimeout):
            conn.wait_vehicle(timeout=0.3)


def test_receive_timeout_runs_on_the_connection_clock(vehicle):
    """recv(timeout) measures the timeout on the injected (scaled) clock."""
    clock = ScaledClock(speedup=40.0)
    with MavConnection(
        f"udpout:127.0.0.1:{vehicle.port_number}", ConnectionParams(heartbeat_rate=0), clock
    ) as conn:
        link = conn.vehicle(5)
        t0 = clock.monotonic()
        assert link.recv(4.0) is None
        assert clock.monotonic() - t0 >= 4.0


def test_signing_hook_runs_before_anything_is_sent(vehicle):
    """The signing hook gets the pymavlink connection first; every message we send is signed."""
    key = bytes(range(32))
    seen = []

    def sign(f):
        seen.append(f.mav.total_packets_sent)
        f.setup_signing(key, sign_outgoing=True, link_id=7)

    vehicle.setup_signing(key, sign_outgoing=False)
    with MavConnection(
        f"udpout:127.0.0.1:{vehicle.port_number}", ConnectionParams(heartbeat_rate=20), signing=sign
    ):
        hb = vehicle.recv_match(type="HEARTBEAT", blocking=True, timeout=5)
    assert seen == [0]
    assert hb is not None and hb.get_signed() and hb._link_id == 7
