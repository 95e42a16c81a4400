"""The simulated autopilot's mission protocol on the wire, driven by a hand-made pymavlink peer."""

from __future__ import annotations

import time
from dataclasses import replace

import pytest

from mission_export.autopilot import VehicleParams
from mission_export.autopilot.mission_store import StoreParams
from mission_export.items import MavCmd, MavFrame, MissionItem
from mission_export.link.lossy import LossParams
from mission_export.link.mav import mavlink as M
from sitl_tests.pymav_ground import Ground, running_vehicle

LAT, LON, ALT = 60.16952, 24.95253, 15.0


def mission(n: int, offset: float = 0.0) -> list[MissionItem]:
    """A takeoff and n-1 waypoints north of home."""
    items = [MissionItem.at(0, MavCmd.NAV_TAKEOFF, LAT, LON, 10.0)]
    items += [
        MissionItem.at(i, MavCmd.NAV_WAYPOINT, LAT + (20 * i + offset) * 9e-6, LON, 10.0 + i)
        for i in range(1, n)
    ]
    return items


def same(a: list[MissionItem], b: list[MissionItem]) -> bool:
    """Equal in every wire field except ``current`` (the vehicle flags its current item)."""
    return [replace(x, current=0) for x in a] == [replace(x, current=0) for x in b]


@pytest.mark.parametrize("flavour", ["px4", "ardupilot"])
def test_upload_download_clear(flavour: str) -> None:
    """Upload, download and clear over UDP give back exactly the items sent."""
    with running_vehicle(VehicleParams(flavour=flavour)) as (_, g):
        items = mission(6)
        assert g.upload(items) == M.MAV_MISSION_ACCEPTED
        assert same(g.download(), items)
        g.mav.mission_clear_all_send(1, 1, 0)
        ack = g.recv("MISSION_ACK")
        assert ack.type == M.MAV_MISSION_ACCEPTED
        assert g.download() == []


def test_vehicle_re_requests_a_withheld_item() -> None:
    """An item the ground does not send is requested again every request_timeout."""
    store = StoreParams(request_timeout=0.2, upload_timeout=5.0)
    with running_vehicle(VehicleParams(store=store)) as (_, g):
        items = mission(3)
        g.mav.mission_count_send(1, 1, 3, 0)
        t0 = time.monotonic()
        seen = []
        while len(seen) < 4 and time.monotonic() - t0 < 10.0:
            m = g.recv("MISSION_REQUEST_INT", 0.5)
            if m is not None:
                seen.append(m.seq)
        elapsed = time.monotonic() - t0
        # First request plus three re-requests, and never faster than one per 0.2 s.
        assert seen == [0, 0, 0, 0]
        assert elapsed >= 3 * 0.2 - 0.05
        g.drain()
        g.send_item(items[0])
        for _ in range(2):
            req = g.recv("MISSION_REQUEST_INT", cond=lambda m: m.seq > 0)
            g.send_item(items[req.seq])
        assert g.recv("MISSION_ACK").type == M.MAV_MISSION_ACCEPTED


def test_lost_final_ack_recovered_by_resending_last_item() -> None:
    """If the ground misses the final ACK and sends the last item again, the ACK comes again."""
    with running_vehicle() as (v, g):
        items = mission(3)
        g.mav.mission_count_send(1, 1, 3, 0)
        for _ in range(3):
            req = g.recv("MISSION_REQUEST_INT")
            g.send_item(items[req.seq])
        assert g.recv("MISSION_ACK").type == M.MAV_MISSION_ACCEPTED
        g.send_item(items[-1])  # as if that ACK had been lost
        assert g.recv("MISSION_ACK").type == M.MAV_MISSION_ACCEPTED
        with v.lock:
            assert same(list(v.store.items()), items)


def test_legacy_requests_and_items() -> None:
    """A vehicle asking with legacy MISSION_REQUEST takes MISSION_ITEM replies; a legacy
    MISSION_REQUEST for download gets MISSION_ITEM (PX4) with float degrees."""
    store = StoreParams(legacy_requests=True, legacy_reply="float")
    with running_vehicle(VehicleParams(store=store)) as (_, g):
        items = mission(3)
        g.mav.mission_count_send(1, 1, 3, 0)
        for _ in range(3):
            req = g.recv(["MISSION_REQUEST", "MISSION_REQUEST_INT"])
            assert req.get_type() == "MISSION_REQUEST"
            it = items[req.seq]
            g.mav.mission_item_send(
                1, 1, it.seq, it.frame, it.command, 0, 1, *it.params, it.lat, it.lon, it.z, 0
            )
        assert g.recv("MISSION_ACK").type == M.MAV_MISSION_ACCEPTED
        g.mav.mission_request_send(1, 1, 2, 0)
        got = g.recv(["MISSION_ITEM", "MISSION_ITEM_INT"])
        assert got.get_type() == "MISSION_ITEM"
        assert got.x == pytest.approx(items[2].lat, abs=1e-6)
        assert got.z == items[2].z


@pytest.mark.parametrize("flavour", ["px4", "ardupilot"])
def test_partial_upload_times_out_atomic_vs_in_place(flavour: str) -> None:
    """An upload abandoned half-way: PX4 (atomic) keeps the old mission, ArduPilot (in-place)
    holds new items up to the interruption, then old ones; ArduPilot also NACKs CANCELLED."""
    with running_vehicle(VehicleParams(flavour=flavour), speedup=20) as (_, g):
        old, new = mission(6), mission(5, offset=500.0)
        assert g.upload(old) == M.MAV_MISSION_ACCEPTED
        g.mav.mission_count_send(1, 1, 5, 0)
        for _ in range(2):
            req = g.recv("MISSION_REQUEST_INT")
            g.send_item(new[req.seq])
        # Upload timeout is 5 s (PX4) / 8 s (ArduPilot) simulated, under 0.5 s real here.
        if flavour == "ardupilot":
            ack = g.recv("MISSION_ACK", 3.0)
            assert ack.type == M.MAV_MISSION_OPERATION_CANCELLED
        else:
            text = g.recv("STATUSTEXT", 3.0, lambda m: "timeout" in m.text.lower())
            assert text is not None
        got = g.download()
        if flavour == "px4":
            assert same(got, old)
        else:
            assert same(got, [*new[:2], *old[2:5]])


@pytest.mark.parametrize(
    ("item", "result"),
    [
        (
            MissionItem.at(1, MavCmd.NAV_WAYPOINT, LAT, LON, 10, frame=MavFrame.LOCAL_NED),
            M.MAV_MISSION_UNSUPPORTED_FRAME,
        ),
        (MissionItem.at(1, 183, LAT, LON, 10), M.MAV_MISSION_UNSUPPORTED),  # DO_SET_SERVO
        (
            MissionItem.at(1, MavCmd.NAV_WAYPOINT, LAT, LON, 10, param1=-2),
            M.MAV_MISSION_INVALID_PARAM1,
        ),
        (
            MissionItem(1, MavFrame.MISSION, MavCmd.DO_CHANGE_SPEED, param1=1, param2=1000),
            M.MAV_MISSION_INVALID_PARAM2,
        ),
    ],
)
def test_bad_items_nacked_on_the_wire(item: MissionItem, result: int) -> None:
    """A bad item in an upload gets MISSION_ACK with its MAV_MISSION_RESULT; old mission kept."""
    with running_vehicle() as (_, g):
        old = mission(3)
        g.upload(old)
        assert g.upload([mission(1)[0], item, *mission(3)[2:]]) == result
        assert same(g.download(), old)


def test_no_space_and_forced_nack() -> None:
    """Too many items: NO_SPACE. The test hook forces any code, here DENIED at item 2."""
    with running_vehicle(VehicleParams(store=StoreParams(max_items=10))) as (v, g):
        assert g.upload(mission(11)) == M.MAV_MISSION_NO_SPACE
        with v.lock:
            v.store.force_nack(M.MAV_MISSION_DENIED, at_seq=2)
        assert g.upload(mission(5)) == M.MAV_MISSION_DENIED
        assert g.upload(mission(5)) == M.MAV_MISSION_ACCEPTED


def test_second_ground_station_denied_during_upload() -> None:
    """While one ground station uploads, another's MISSION_COUNT is denied."""
    with running_vehicle() as (v, g):
        other = Ground(v.port, sysid=200, compid=1)
        try:
            other.hello()
            g.mav.mission_count_send(1, 1, 4, 0)
            assert g.recv("MISSION_REQUEST_INT") is not None
            other.mav.mission_count_send(1, 1, 2, 0)
            ack = other.recv("MISSION_ACK", cond=lambda m: m.target_system == 200)
            assert ack.type == M.MAV_MISSION_DENIED
        finally:
            other.close()


def test_set_current_broadcasts_mission_current() -> None:
    """MISSION_SET_CURRENT answers with MISSION_CURRENT; an invalid seq with a STATUSTEXT."""
    with running_vehicle() as (_, g):
        g.upload(mission(5))
        g.mav.mission_set_current_send(1, 1, 3)
        assert g.recv("MISSION_CURRENT", cond=lambda m: m.seq == 3) is not None
        g.mav.mission_set_current_send(1, 1, 9)
        text = g.recv("STATUSTEXT", cond=lambda m: "not in the mission" in m.text)
        assert text is not None


def robust_upload(
    g: Ground, items: list[MissionItem], timeout: float = 0.3, tries: int = 40
) -> int | None:
    """A minimal retrying uploader: resend COUNT until a request, the last item until an ACK."""
    g.drain()
    g.mav.mission_count_send(1, 1, len(items), 0)
    got_request = False
    last_sent = -1
    for _ in range(tries):
        m = g.recv(["MISSION_REQUEST_INT", "MISSION_ACK"], timeout)
        if m is None:
            if not got_request:
                g.mav.mission_count_send(1, 1, len(items), 0)
            elif last_sent == len(items) - 1:
                g.send_item(items[-1])
            continue
        if m.get_type() == "MISSION_ACK":
            return int(m.type)
        got_request = True
        last_sent = m.seq
        g.send_item(items[m.seq])
    return None


@pytest.mark.parametrize("seed", range(3))
def test_lossy_vehicle_link(seed: int) -> None:
    """With 20 % loss both ways the vehicle drops about that share of heartbeats, and its
    re-requests let a simple retrying ground finish an upload that downloads intact."""
    loss = LossParams(drop=0.2, duplicate=0.05, reorder=0.05)
    params = VehicleParams(
        uplink_loss=loss, downlink_loss=loss, seed=seed, store=StoreParams(request_timeout=0.1)
    )
    with running_vehicle(params, speedup=10) as (v, g):
        items = mission(12)
        assert robust_upload(g, items) == M.MAV_MISSION_ACCEPTED
        with v.lock:
            assert same(list(v.store.items()), items)
        end = time.monotonic() + 20.0
        n = dropped = 0
        while n < 300 and time.monotonic() < end:  # let telemetry flow
            time.sleep(0.1)
            with v.lock:
                n, dropped = v.link.downlink.stats.pushed, v.link.downlink.stats.dropped
        assert n >= 300
        assert abs(dropped - 0.2 * n) < 4 * (n * 0.2 * 0.8) ** 0.5
