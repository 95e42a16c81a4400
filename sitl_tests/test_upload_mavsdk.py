"""Our mission client against MAVSDK's MissionRawServer, an independent vehicle side, over UDP."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest

from mission_export.items import MavCmd, MavFrame, MissionItem
from mission_export.link.connection import MavConnection
from mission_export.link.transfer import MissionClient, MissionState, TransferParams
from sitl_tests.mavsdk_vehicle import MavsdkVehicle


def mission(n: int, seed: int) -> list[MissionItem]:
    """Seeded takeoff, waypoints (holds, NaN yaw), speed changes and a landing."""
    rng = np.random.default_rng(seed)
    items = [MissionItem.at(0, MavCmd.NAV_TAKEOFF, 47.397, 8.545, 20.0, param4=math.nan)]
    for i in range(1, n - 1):
        if i % 7 == 0:
            items.append(
                MissionItem(
                    seq=i,
                    frame=MavFrame.MISSION,
                    command=MavCmd.DO_CHANGE_SPEED,
                    param1=1.0,
                    param2=float(rng.uniform(2, 12)),
                    param3=-1.0,
                )
            )
        else:
            items.append(
                MissionItem.at(
                    i,
                    MavCmd.NAV_WAYPOINT,
                    47.397 + rng.uniform(-0.005, 0.005),
                    8.545 + rng.uniform(-0.005, 0.005),
                    float(rng.uniform(10, 80)),
                    param1=float(rng.uniform(0, 3)),
                    param2=1.5,
                    param4=math.nan,
                )
            )
    items.append(MissionItem.at(n - 1, MavCmd.NAV_LAND, 47.397, 8.545, 0.0, param4=math.nan))
    return items


def fence(n: int, seed: int) -> list[MissionItem]:
    """One exclusion polygon of n vertices (mission_type 1)."""
    rng = np.random.default_rng(seed)
    return [
        MissionItem(
            seq=i,
            frame=MavFrame.GLOBAL_INT,
            command=MavCmd.FENCE_POLYGON_VERTEX_EXCLUSION,
            param1=float(n),
            x=473970000 + int(rng.integers(-9999, 9999)),
            y=85450000 + int(rng.integers(-9999, 9999)),
            mission_type=1,
        )
        for i in range(n)
    ]


def mavsdk_view(raw) -> list[MissionItem]:
    """MAVSDK's own MissionItem objects as ours."""
    return [
        MissionItem(
            seq=m.seq,
            frame=m.frame,
            command=m.command,
            current=m.current,
            autocontinue=m.autocontinue,
            param1=m.param1,
            param2=m.param2,
            param3=m.param3,
            param4=m.param4,
            x=m.x,
            y=m.y,
            z=m.z,
            mission_type=m.mission_type,
        )
        for m in raw
    ]


def equal_on_wire(a: list[MissionItem], b: list[MissionItem]) -> bool:
    """Same commands, frames, autocontinue, exact degE7, float32 params and z (NaN == NaN)."""
    if len(a) != len(b):
        return False
    ints = lambda items: np.array([[i.command, i.frame, i.autocontinue, i.x, i.y] for i in items])  # noqa: E731
    flts = lambda items: np.float32([[i.param1, i.param2, i.param3, i.param4, i.z] for i in items])  # noqa: E731
    return bool(np.array_equal(ints(a), ints(b))) and bool(
        np.array_equal(flts(a), flts(b), equal_nan=True)
    )


def wait_for(predicate, timeout=5.0):
    """Poll until predicate() is true (MAVSDK calls back from its own thread)."""
    end = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() > end:
            return False
        time.sleep(0.01)
    return True


@pytest.fixture(scope="module")
def vehicle():
    """A MAVSDK MissionRawServer vehicle, sysid 3 (shared: every test uploads first)."""
    with MavsdkVehicle(sysid=3) as v:
        yield v


@pytest.fixture(scope="module")
def client(vehicle):
    """Our client connected to it."""
    with MavConnection(vehicle.url) as conn:
        info = conn.wait_vehicle(3, timeout=10)
        link = conn.vehicle(3, info.compid)
        yield MissionClient(link, TransferParams(attempts=1))
        link.close()


@pytest.mark.parametrize("with_fence", [False, True])
def test_upload_download_clear(vehicle, client, with_fence):
    """Upload (verified), MAVSDK got exactly our items, download returns them, clear empties."""
    items = mission(60, seed=1)
    clears = vehicle.cleared.count(0)
    out = client.upload_verified(items)
    assert out.state is MissionState.VERIFIED and out.acked and out.count == 60
    assert wait_for(lambda: vehicle.incoming)
    result, raw = vehicle.incoming[-1]
    assert result == "SUCCESS" and equal_on_wire(mavsdk_view(raw), items)
    if with_fence:
        f = fence(7, seed=2)
        assert client.upload_verified(f, 1).state is MissionState.VERIFIED
        assert equal_on_wire(client.download(1), f)
    assert equal_on_wire(client.download(0), items)
    client.clear(0)
    assert client.download(0) == []
    assert wait_for(lambda: vehicle.cleared.count(0) == clears + 1)
    if with_fence:
        assert equal_on_wire(client.download(1), f)  # a mission clear leaves the fence


def test_large_mission_and_replacement(vehicle, client):
    """A 500-item mission, then a shorter one: each read back exactly, the old one gone."""
    big, small = mission(500, seed=3), mission(12, seed=4)
    client.upload_verified(big)
    assert equal_on_wire(client.download(), big)
    client.upload_verified(small)
    assert equal_on_wire(client.download(), small)


def test_empty_upload_clears(vehicle, client):
    """Uploading zero items leaves the vehicle with none (mavlink.io: same as a clear)."""
    client.upload_verified(mission(5, seed=5))
    out = client.upload_verified([])
    assert out.count == 0 and client.download() == []


def test_set_current(vehicle, client):
    """Set current reaches MissionRawServer (legacy MISSION_SET_CURRENT, MISSION_CURRENT back)."""
    client.upload_verified(mission(10, seed=6))
    current = []
    vehicle.server.subscribe_current_item_changed(lambda item, _ud: current.append(item.seq))
    client.set_current(4)
    assert wait_for(lambda: 4 in current)


@pytest.fixture
def served(monkeypatch):
    """How many requests the receive thread's tight item loop answered (ItemPhase.serve)."""
    from mission_export.link import item_loop

    counts: list[int] = []
    serve = item_loop.ItemPhase.serve

    def counting(self, *args):
        out = serve(self, *args)
        counts.append(out[1])
        return out

    monkeypatch.setattr(item_loop.ItemPhase, "serve", counting)
    return counts


def test_tight_item_loop_uploads_what_mavsdk_receives(vehicle, client, served):
    """A 300-item upload, its requests answered by the tight loop, is what MissionRawServer
    reports it received (its own decoding) and what it gives back on download."""
    items = mission(300, seed=11)
    before = len(vehicle.incoming)
    out = client.upload_verified(items)
    assert out.state is MissionState.VERIFIED
    assert sum(served) > 250  # the loop did the item phase, not the per-message way
    assert wait_for(lambda: len(vehicle.incoming) > before)
    result, received = vehicle.incoming[-1]
    assert result == "SUCCESS" and equal_on_wire(mavsdk_view(received), items)


@pytest.fixture(scope="module")
def quick_vehicle():
    """A MissionRawServer vehicle (sysid 4) with a short re-request timeout, for lossy runs."""
    with MavsdkVehicle(sysid=4, timeout_s=0.1) as v:
        yield v


@pytest.mark.parametrize("seed", range(2))
def test_tight_item_loop_at_ten_percent_loss(quick_vehicle, seed, served):
    """Through a proxy dropping 10 % of the datagrams each way (seeded), a 60-item upload to
    MissionRawServer completes verified, MAVSDK holding exactly the mission; the tight loop
    answered most requests and the rest (re-requests, resends) went the ordinary way."""
    from sitl_tests.lossy_proxy import LossyProxy

    vehicle = quick_vehicle
    items = mission(60, seed=20 + seed)
    params = TransferParams(timeout=0.15, item_timeout=0.05, attempts=3, ack_retries=2)
    before = len(vehicle.incoming)
    with LossyProxy(vehicle.port, seed=seed, loss=0.1) as proxy:
        with MavConnection(proxy.url) as conn:
            info = conn.wait_vehicle(4, timeout=10)
            client = MissionClient(conn.vehicle(4, info.compid), params)
            out = client.upload_verified(items)
    assert out.state is MissionState.VERIFIED
    assert sum(served) > 30
    assert wait_for(lambda: len(vehicle.incoming) > before)
    assert equal_on_wire(mavsdk_view(vehicle.incoming[-1][1]), items)
