"""Our mission client against the simulated autopilot over UDP: lossy links, NACKs, in-place.

The vehicle's own store (``vehicle.store.items()``) is the ground truth the client never sees;
every "verified" is checked against it. Vehicles run on a shared ScaledClock and so does the
client, so protocol timeouts shrink with the speed-up and lossy runs stay short.
"""

from __future__ import annotations

import io

import pytest

from mission_export.autopilot import Fleet, VehicleParams
from mission_export.link import results as r
from mission_export.link.connection import MavConnection
from mission_export.link.fleet_upload import FleetUploadParams, VehiclePlan, upload_fleet
from mission_export.link.lossy import LossParams
from mission_export.link.mav import mavlink
from mission_export.link.progress import ProgressDisplay
from mission_export.link.transfer import MissionClient, MissionState, TransferParams, UploadFailed
from sitl_tests.lossy_proxy import LossyProxy
from sitl_tests.test_upload_mavsdk import equal_on_wire, fence, mission

SPEEDUP = 5.0
LOSSY = LossParams(drop=0.2, duplicate=0.05, reorder=0.05)


def client_for(fleet, vehicle, url=None, params=None):
    """A connection to one vehicle on the fleet clock and a client (the caller closes it)."""
    conn = MavConnection(url or vehicle.url, clock=fleet.clock)
    info = conn.wait_vehicle(vehicle.sysid, timeout=20)
    return conn, MissionClient(conn.vehicle(vehicle.sysid, info.compid), params or TransferParams())


@pytest.mark.parametrize("flavour", ["px4", "ardupilot"])
def test_lossy_uploads_verified_or_unknown(flavour):
    """20 % loss both ways with duplicates and reordering: verified means the vehicle holds it."""
    verified = 0
    for seed in range(4):
        template = VehicleParams(flavour=flavour, uplink_loss=LOSSY, downlink_loss=LOSSY, seed=seed)
        items, geofence = mission(12, seed=seed), fence(5, seed=seed)
        with Fleet.launch(1, template, speedup=SPEEDUP) as fleet:
            vehicle = fleet.vehicles[0]
            conn, client = client_for(fleet, vehicle, params=TransferParams(attempts=3))
            with conn:
                try:
                    client.upload_verified(items)
                    client.upload_verified(geofence, 1)
                except UploadFailed as exc:
                    assert exc.state is MissionState.UNKNOWN and "UNKNOWN" in str(exc)
                    continue
            assert equal_on_wire(list(vehicle.store.items(0)), items), f"{flavour} seed {seed}"
            assert equal_on_wire(list(vehicle.store.items(1)), geofence), f"{flavour} seed {seed}"
            verified += 1
    assert verified >= 3


@pytest.fixture(scope="module")
def px4():
    """One lossless PX4-flavoured vehicle, for the NACK and ACK tests."""
    with Fleet.launch(1, VehicleParams(flavour="px4"), speedup=SPEEDUP) as fleet:
        yield fleet


@pytest.mark.parametrize(
    "code", [c for c in r.MavMissionResult if c != r.MavMissionResult.ACCEPTED]
)
def test_each_nack_code_from_the_vehicle_is_typed(px4, code):
    """A vehicle refusing the upload with each MAV_MISSION_RESULT gives that code's error class."""
    vehicle = px4.vehicles[0]
    vehicle.store.force_nack(int(code), times=2)
    conn, client = client_for(px4, vehicle)
    with conn, pytest.raises(UploadFailed) as info:
        client.upload_verified(mission(6, seed=1))
    cause = info.value.cause
    assert isinstance(cause, r.MissionResultError) and cause.result == code
    assert type(cause) is r.mission_result_error("v", "op", int(code)).__class__
    assert f"MAV_MISSION_{code.name}" in str(info.value) and f"sysid {vehicle.sysid}" in str(
        info.value
    )


def test_lost_final_ack_recovered_by_repeating_the_last_item(px4):
    """The first final ACK is dropped; the repeated last item makes the vehicle ACK again."""
    vehicle = px4.vehicles[0]
    dropped = []

    def drop_first_ack(direction, msgs):
        hit = direction == "down" and msgs[0].get_type() == "MISSION_ACK" and not dropped
        if hit:
            dropped.append(msgs[0])
        return hit

    items = mission(10, seed=2)
    with LossyProxy(vehicle.port, drop=drop_first_ack) as proxy:
        conn, client = client_for(px4, vehicle, proxy.url)
        with conn:
            out = client.upload_verified(items)
    assert dropped and out.acked and out.state is MissionState.VERIFIED
    assert equal_on_wire(list(vehicle.store.items(0)), items)


def test_every_ack_lost_is_settled_by_read_back(px4):
    """No MISSION_ACK ever reaches us: the upload is still verified by downloading it."""
    vehicle = px4.vehicles[0]
    items = mission(7, seed=3)

    def drop_acks(direction, msgs):
        return direction == "down" and msgs[0].get_type() == "MISSION_ACK"

    with LossyProxy(vehicle.port, drop=drop_acks) as proxy:
        conn, client = client_for(px4, vehicle, proxy.url)
        with conn:
            out = client.upload_verified(items)
    assert out.state is MissionState.VERIFIED and not out.acked
    assert equal_on_wire(list(vehicle.store.items(0)), items)


def test_in_place_vehicle_after_failed_upload_holds_a_mix():
    """ArduPilot-style storage refusing item 5: the client says UNKNOWN, and the vehicle indeed
    holds the new items 0-4 followed by old ones."""
    with Fleet.launch(
        1, VehicleParams(flavour="ardupilot", storage="in-place"), speedup=SPEEDUP
    ) as fleet:
        vehicle = fleet.vehicles[0]
        old, new = mission(12, seed=4), mission(10, seed=5)
        conn, client = client_for(fleet, vehicle)
        with conn:
            client.upload_verified(old)
            vehicle.store.force_nack(mavlink.MAV_MISSION_INVALID_PARAM1, at_seq=5)
            with pytest.raises(UploadFailed) as info:
                client.upload_verified(new)
        assert info.value.state is MissionState.UNKNOWN
        assert isinstance(info.value.cause, r.MissionInvalidParam)
        held = list(vehicle.store.items(0))
        assert not equal_on_wire(held, old) and not equal_on_wire(held, new)
        assert equal_on_wire(held[:5], new[:5]) and equal_on_wire(held[5:], old[5 : len(held)])


def test_fleet_upload_to_simulated_vehicles():
    """Six vehicles at once, mission and fence each: all verified, as the vehicles hold them."""
    with Fleet.launch(6, VehicleParams(), speedup=SPEEDUP) as fleet:
        plans = [
            VehiclePlan(
                f"uav{i + 1}",
                v.sysid,
                v.url,
                tuple(mission(20 + i, seed=i)),
                tuple(fence(4, seed=i)),
            )
            for i, v in enumerate(fleet.vehicles)
        ]
        stream = io.StringIO()
        display = ProgressDisplay([p.name for p in plans], stream)
        out = upload_fleet(plans, FleetUploadParams(), fleet.clock, display)
        assert all(o.ok for o in out), [o.line() for o in out]
        for plan, v in zip(plans, fleet.vehicles, strict=True):
            assert equal_on_wire(list(v.store.items(0)), list(plan.mission))
            assert equal_on_wire(list(v.store.items(1)), list(plan.fence))
        assert "uav6  fence verify 4/4" in stream.getvalue()


@pytest.mark.parametrize(("flavour", "verified"), [("ardupilot", True), ("px4", False)])
def test_arducopter_storage_verifies_only_on_an_ardupilot_vehicle(flavour, verified):
    """A vehicle that keeps holds as whole seconds and drops acceptance radii (ArduCopter's
    storage) verifies when its HEARTBEAT says ArduPilot, and is a mismatch for any other."""
    from dataclasses import replace

    from mission_export.autopilot.flavours import get_flavour
    from mission_export.stored import ardupilot_stored

    store = replace(get_flavour(flavour).store, param_storage="ardupilot")
    items = mission(15, seed=4)
    assert any(ardupilot_stored(it) != it for it in items)
    with Fleet.launch(1, VehicleParams(flavour=flavour, store=store), speedup=SPEEDUP) as fleet:
        vehicle = fleet.vehicles[0]
        conn, client = client_for(fleet, vehicle, params=TransferParams(attempts=1))
        with conn:
            if verified:
                client.upload_verified(items)
            else:
                with pytest.raises(UploadFailed, match=r"differ|param"):
                    client.upload_verified(items)
        kept = list(vehicle.store.items(0))
        assert equal_on_wire(kept, [ardupilot_stored(it) for it in items])
