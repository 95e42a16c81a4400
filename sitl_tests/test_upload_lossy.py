"""Uploads via a lossy UDP proxy to MAVSDK's MissionRawServer: verified-identical, or an error."""

from __future__ import annotations

import pytest

from mission_export.link.connection import MavConnection
from mission_export.link.results import HeartbeatTimeout, TransferTimeout
from mission_export.link.transfer import MissionClient, MissionState, TransferParams, UploadFailed
from sitl_tests.lossy_proxy import LossyProxy
from sitl_tests.mavsdk_vehicle import MavsdkVehicle, free_udp_port
from sitl_tests.test_upload_mavsdk import equal_on_wire, mavsdk_view, mission, wait_for

# Short protocol timeouts on both sides keep many lossy runs fast on loopback (RTT well under 1 ms).
VEHICLE_TIMEOUT = 0.2
PARAMS = TransferParams(timeout=0.25, item_timeout=0.05, attempts=3, ack_retries=2)


@pytest.fixture(scope="module")
def vehicle():
    """One MAVSDK vehicle for the module; every test uploads before it checks."""
    with MavsdkVehicle(sysid=6, timeout_s=VEHICLE_TIMEOUT) as v:
        yield v


def client_through(proxy, params=PARAMS):
    """A connection through the proxy and a client on it (caller closes the connection)."""
    conn = MavConnection(proxy.url)
    info = conn.wait_vehicle(6, timeout=10)
    return conn, MissionClient(conn.vehicle(6, info.compid), params)


def test_lossy_link_verified_or_clear_error(vehicle):
    """20 % loss each way plus duplicates and reordering, seeded runs: success only with the exact
    mission (as MAVSDK itself received it), else an error saying the mission is UNKNOWN."""
    verified = 0
    for seed in range(4):
        items = mission(10, seed=100 + seed)
        with LossyProxy(vehicle.port, seed=seed, loss=0.2, duplicate=0.05, reorder=0.05) as proxy:
            conn, client = client_through(proxy)
            with conn:
                try:
                    out = client.upload_verified(items)
                except UploadFailed as exc:
                    assert exc.state is MissionState.UNKNOWN and "UNKNOWN" in str(exc)
                    assert "sysid 6 at" in str(exc)
                    continue
        assert out.state is MissionState.VERIFIED
        assert wait_for(lambda: vehicle.incoming and vehicle.incoming[-1][0] == "SUCCESS")
        assert equal_on_wire(mavsdk_view(vehicle.incoming[-1][1]), items), f"seed {seed}"
        verified += 1
    assert verified >= 3


def test_lost_final_ack_is_settled_by_read_back(vehicle):
    """Every MISSION_ACK from the vehicle dropped: not acknowledged, yet verified by download."""
    items = mission(9, seed=7)

    def drop_acks(direction, msgs):
        return direction == "down" and msgs[0].get_type() == "MISSION_ACK"

    with LossyProxy(vehicle.port, drop=drop_acks) as proxy:
        conn, client = client_through(proxy)
        with conn:
            out = client.upload_verified(items)
    assert out.state is MissionState.VERIFIED and not out.acked
    assert any("ACK not heard" in note for note in out.notes)
    assert equal_on_wire(mavsdk_view(vehicle.incoming[-1][1]), items)


def test_vehicle_that_never_answers_times_out_naming_it(vehicle):
    """Heartbeats pass but no mission message reaches the vehicle: TransferTimeout naming it."""

    def drop_mission(direction, msgs):
        return direction == "up" and msgs[0].get_type().startswith("MISSION")

    params = TransferParams(timeout=0.1, retries=3, attempts=1)
    with LossyProxy(vehicle.port, drop=drop_mission) as proxy:
        conn, client = client_through(proxy, params)
        with conn:
            with pytest.raises(UploadFailed) as info:
                client.upload_verified(mission(5, seed=8))
    cause = info.value.cause
    assert isinstance(cause, TransferTimeout) and cause.attempts == 4
    assert f"sysid 6 at udpout:127.0.0.1:{proxy.port}: mission upload timed out" in str(cause)


def test_no_vehicle_on_the_url():
    """Nothing listening: the heartbeat wait fails naming the URL."""
    url = f"udpout:127.0.0.1:{free_udp_port()}"
    with MavConnection(url) as conn, pytest.raises(HeartbeatTimeout, match=f"{url}: no heartbeat"):
        conn.wait_vehicle(1, timeout=0.3)


def test_link_cut_mid_upload_leaves_mission_unknown(vehicle):
    """A link cut after 5 items: the client reports UNKNOWN, and the vehicle indeed holds neither
    the old mission nor the new one (MAVSDK keeps what arrived before the cut)."""
    old, new = mission(8, seed=9), mission(14, seed=10)
    with LossyProxy(vehicle.port) as proxy:
        conn, client = client_through(proxy, TransferParams(timeout=0.1, retries=2, attempts=1))
        with conn:
            client.upload_verified(old)
            sent = []

            def cut(direction, msgs):
                if direction == "up" and msgs[0].get_type() == "MISSION_ITEM_INT":
                    sent.append(msgs[0].seq)
                return direction == "up" and len(sent) > 5 and msgs[0].get_type() != "HEARTBEAT"

            proxy.drop = cut
            with pytest.raises(UploadFailed) as info:
                client.upload_verified(new)
            assert info.value.state is MissionState.UNKNOWN
            assert wait_for(lambda: vehicle.incoming[-1][0] != "SUCCESS", timeout=10)
            proxy.drop = None
            held = client.download()
    assert not equal_on_wire(held, old) and not equal_on_wire(held, new)
