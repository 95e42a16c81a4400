"""Mission protocol client against an in-memory vehicle on a virtual clock."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from gcsplan.errors import LinkError, ParameterError
from mission_export.items import MissionItem
from mission_export.link import results as r
from mission_export.link.download import DownloadMachine
from mission_export.link.mav import mavlink
from mission_export.link.transfer import (
    MissionClient,
    MissionState,
    TransferParams,
    UploadFailed,
    run_exchange,
)

FAST = TransferParams(attempts=1)


def same_items(a: list[MissionItem], b: list[MissionItem]) -> bool:
    """Field-by-field equality as the wire carries it (float32 params, NaN == NaN)."""
    if len(a) != len(b):
        return False
    for x, y in zip(a, b, strict=True):
        if (x.command, x.frame, x.autocontinue, x.x, x.y) != (
            y.command,
            y.frame,
            y.autocontinue,
            y.x,
            y.y,
        ):
            return False
        pa = np.float32([x.param1, x.param2, x.param3, x.param4, x.z])
        pb = np.float32([y.param1, y.param2, y.param3, y.param4, y.z])
        if not np.array_equal(pa, pb, equal_nan=True):
            return False
    return True


@pytest.mark.parametrize("n", [0, 1, 2, 37, 500])
@pytest.mark.parametrize("storage", ["atomic", "inplace"])
def test_clean_upload_is_verified_and_stored(fakes, n, storage):
    """On a clean link every upload is verified and the vehicle stores exactly the items sent."""
    items = fakes.waypoints(n, seed=n)
    vehicle = fakes.Vehicle(storage=storage)
    out = MissionClient(fakes.Link(vehicle), FAST).upload_verified(items)
    assert out.state is MissionState.VERIFIED and out.acked and out.count == n
    assert same_items(vehicle.stored[0], items)


def test_mission_and_fence_are_stored_apart(fakes):
    """A fence upload does not touch the mission, and both read back as sent."""
    mission, fence = fakes.waypoints(20, 1), fakes.waypoints(6, 2, mission_type=1)
    vehicle = fakes.Vehicle()
    client = MissionClient(fakes.Link(vehicle), FAST)
    client.upload_verified(mission, 0)
    client.upload_verified(fence, 1)
    assert same_items(vehicle.stored[0], mission) and same_items(vehicle.stored[1], fence)
    assert same_items(client.download(1), fence) and same_items(client.download(0), mission)


def test_download_keeps_nan_params_and_exact_degE7(fakes):
    """A download returns the stored items with NaN params and exact degE7 coordinates."""
    stored = [
        MissionItem(seq=0, frame=6, command=16, param4=math.nan, x=-899999999, y=1799999999, z=1.5)
    ]
    vehicle = fakes.Vehicle(stored={0: stored, 1: [], 2: []})
    got = MissionClient(fakes.Link(vehicle), FAST).download()
    assert got[0].x == -899999999 and got[0].y == 1799999999 and math.isnan(got[0].param4)


@pytest.mark.parametrize("storage", ["atomic", "inplace"])
def test_lossy_link_never_reports_a_wrong_mission(fakes, storage):
    """20 % loss both ways, duplicates, reordering: verified means identical, else a clear error."""
    outcomes = {"verified": 0, "failed": 0}
    for seed in range(40):
        old = fakes.waypoints(15, seed=1000 + seed)
        new = fakes.waypoints(25, seed=seed)
        vehicle = fakes.Vehicle(storage=storage, stored={0: list(old), 1: [], 2: []})
        link = fakes.Link(vehicle, seed=seed, loss=0.2, duplicate=0.1, reorder=0.1)
        try:
            out = MissionClient(link, TransferParams(attempts=3)).upload_verified(new)
        except UploadFailed as exc:
            outcomes["failed"] += 1
            assert exc.state is MissionState.UNKNOWN and "UNKNOWN" in str(exc)
            assert link.name in str(exc)
            continue
        outcomes["verified"] += 1
        assert out.state is MissionState.VERIFIED
        assert same_items(vehicle.stored[0], new), (
            f"seed {seed}: reported verified, vehicle differs"
        )
    print(storage, outcomes)
    assert outcomes["verified"] >= 30, outcomes


def test_lost_final_ack_is_recovered_by_repeating_the_last_item(fakes):
    """The first final ACK is dropped; resending the last item makes a PX4-like vehicle re-ACK."""
    dropped = []

    def drop_first_ack(m):
        if m.get_type() == "MISSION_ACK" and not dropped:
            dropped.append(m)
            return True
        return False

    vehicle = fakes.Vehicle(reack_duplicate_last=True)
    link = fakes.Link(vehicle, drop_down=drop_first_ack)
    items = fakes.waypoints(10)
    out = MissionClient(link, FAST).upload_verified(items)
    assert dropped and out.acked and out.state is MissionState.VERIFIED
    resent = [m for m in link.sent if m.get_type() == "MISSION_ITEM_INT" and m.seq == 9]
    assert len(resent) >= 2


def test_final_ack_never_heard_still_verified_by_download(fakes, clock):
    """Every upload ACK lost and no re-ACK: the read-back decides, and it says verified."""
    vehicle = fakes.Vehicle(reack_duplicate_last=False)
    link = fakes.Link(vehicle, clock, drop_down=lambda m: m.get_type() == "MISSION_ACK")
    params = TransferParams(attempts=1, ack_retries=2)
    items = fakes.waypoints(8)
    out = MissionClient(link, params).upload_verified(items)
    assert out.state is MissionState.VERIFIED and not out.acked
    assert any("ACK not heard" in n for n in out.notes)
    assert same_items(vehicle.stored[0], items)


def test_failed_read_back_is_retried_without_reuploading(fakes, clock):
    """A verification download that times out is tried again; the upload is not repeated."""
    dropped = []

    def drop_counts(m):
        if m.get_type() == "MISSION_COUNT" and len(dropped) < 6:
            dropped.append(m)
            return True
        return False

    vehicle = fakes.Vehicle()
    link = fakes.Link(vehicle, clock, drop_down=drop_counts)
    out = MissionClient(link, FAST).upload_verified(fakes.waypoints(5))
    assert out.state is MissionState.VERIFIED and out.attempts == 1
    assert sum(m.get_type() == "MISSION_COUNT" for m in link.sent) == 1
    assert any(n.startswith("read-back 1:") for n in out.notes)


def test_silent_vehicle_times_out_naming_it(fakes, clock):
    """A vehicle that never answers gives TransferTimeout naming it, after (retries+1) timeouts."""
    link = fakes.Link(fakes.Vehicle(silent=True), clock)
    params = TransferParams(timeout=1.5, retries=5, attempts=1)
    with pytest.raises(UploadFailed) as info:
        MissionClient(link, params).upload_verified(fakes.waypoints(3))
    cause = info.value.cause
    assert isinstance(cause, r.TransferTimeout)
    assert link.name in str(info.value) and "mission upload" in str(info.value)
    assert clock.monotonic() == pytest.approx(1.5 * 6)
    assert sum(m.get_type() == "MISSION_COUNT" for m in link.sent) == 6


@pytest.mark.parametrize(
    "code", [c for c in r.MavMissionResult if c != r.MavMissionResult.ACCEPTED]
)
def test_every_nack_code_at_count_is_a_typed_error(fakes, code):
    """Each MAV_MISSION_RESULT refusal is its own error class naming vehicle, operation, code."""
    link = fakes.Link(fakes.Vehicle(nack_count=int(code)))
    with pytest.raises(UploadFailed) as info:
        MissionClient(link, TransferParams(attempts=3)).upload_verified(
            fakes.waypoints(4, mission_type=1), 1
        )
    cause = info.value.cause
    assert isinstance(cause, r.MissionResultError) and cause.result == code
    assert type(cause) is not r.MissionResultError
    assert info.value.attempts == 1  # refusals are not retried
    text = str(cause)
    assert link.name in text and "fence upload" in text and f"MAV_MISSION_{code.name}" in text


def test_refusal_at_count_is_reported_without_waiting(fakes, clock):
    """A vehicle refusing every MISSION_COUNT is reported after two NACKs, not after timeouts."""
    link = fakes.Link(fakes.Vehicle(nack_count=mavlink.MAV_MISSION_NO_SPACE), clock)
    with pytest.raises(r.MissionNoSpace):
        MissionClient(link, FAST).upload(fakes.waypoints(5))
    assert clock.monotonic() < FAST.timeout
    assert sum(m.get_type() == "MISSION_COUNT" for m in link.sent) == 2


def test_single_stale_nack_at_count_does_not_fail(fakes):
    """One NACK answering MISSION_COUNT, then the vehicle takes the resent count: verified."""
    vehicle = fakes.Vehicle(nack_count=mavlink.MAV_MISSION_ERROR, nack_count_times=1)
    items = fakes.waypoints(6)
    out = MissionClient(fakes.Link(vehicle), FAST).upload_verified(items)
    assert out.state is MissionState.VERIFIED and same_items(vehicle.stored[0], items)


@pytest.mark.parametrize("code", [mavlink.MAV_MISSION_ERROR, mavlink.MAV_MISSION_DENIED])
def test_nack_mid_upload_that_the_vehicle_survives(fakes, code):
    """A NACK mid-upload followed by further requests (PX4's busy answer) is not final."""
    vehicle = fakes.Vehicle(spurious_nack=(3, code))
    items = fakes.waypoints(9)
    out = MissionClient(fakes.Link(vehicle), FAST).upload_verified(items)
    assert out.state is MissionState.VERIFIED and same_items(vehicle.stored[0], items)


def test_stale_nack_before_download_count(fakes):
    """A NACK answering MISSION_REQUEST_LIST once, then the real count: the download succeeds."""
    stored = fakes.waypoints(5)
    vehicle = fakes.Vehicle(stored={0: stored, 1: [], 2: []}, nack_list_once=1)
    assert same_items(MissionClient(fakes.Link(vehicle), FAST).download(), stored)


def test_nack_mid_upload_on_inplace_vehicle_leaves_a_mix_reported_unknown(fakes):
    """An ArduPilot-like vehicle refusing item 6 holds new items 0-5 and old ones after: unknown."""
    old, new = fakes.waypoints(12, seed=1), fakes.waypoints(12, seed=2)
    vehicle = fakes.Vehicle(
        storage="inplace",
        stored={0: list(old), 1: [], 2: []},
        nack_item=(6, mavlink.MAV_MISSION_INVALID_PARAM5_X),
    )
    with pytest.raises(UploadFailed) as info:
        MissionClient(fakes.Link(vehicle), FAST).upload_verified(new)
    assert isinstance(info.value.cause, r.MissionInvalidParam) and info.value.cause.param == 5
    assert info.value.state is MissionState.UNKNOWN
    held = vehicle.stored[0]
    assert same_items(held[:6], new[:6]) and same_items(held[6:], old[6:])


def test_vehicle_dying_mid_upload_is_unknown_and_atomic_keeps_old(fakes, clock):
    """A vehicle that stops after 4 items: timeout, unknown; an atomic one keeps the old mission."""
    old, new = fakes.waypoints(5, seed=3), fakes.waypoints(9, seed=4)
    vehicle = fakes.Vehicle(storage="atomic", stored={0: list(old), 1: [], 2: []}, die_after=4)
    with pytest.raises(UploadFailed) as info:
        MissionClient(fakes.Link(vehicle, clock), FAST).upload_verified(new)
    assert isinstance(info.value.cause, r.TransferTimeout) and "item 4" in str(info.value.cause)
    assert same_items(vehicle.stored[0], old)


def test_legacy_mission_request_is_answered_with_item_int(fakes):
    """A vehicle asking with MISSION_REQUEST gets MISSION_ITEM_INT, never the float MISSION_ITEM."""
    vehicle = fakes.Vehicle(legacy=True)
    link = fakes.Link(vehicle)
    items = fakes.waypoints(7)
    MissionClient(link, FAST).upload_verified(items)
    kinds = {m.get_type() for m in link.sent}
    assert "MISSION_ITEM_INT" in kinds and "MISSION_ITEM" not in kinds
    assert "MISSION_REQUEST" in {m.get_type() for m in link.received}
    assert same_items(vehicle.stored[0], items)


def test_invalid_sequence_nacks_on_duplicates_do_not_end_the_upload(fakes):
    """ArduPilot-style NACK INVALID_SEQUENCE for duplicated items is not final."""
    vehicle = fakes.Vehicle(nack_out_of_sequence=True)
    link = fakes.Link(vehicle, seed=5, duplicate=0.5)
    items = fakes.waypoints(30)
    MissionClient(link, FAST).upload_verified(items)
    nacks = [m for m in link.received if m.get_type() == "MISSION_ACK" and m.type == 13]
    assert nacks and same_items(vehicle.stored[0], items)


def test_request_beyond_count_cancels_with_protocol_error(fakes):
    """A vehicle asking for an item past the count gets a cancelling ACK and a protocol error."""
    vehicle = fakes.Vehicle()
    original = vehicle._on_count
    vehicle._on_count = lambda count, mt, now: original(count + 3, mt, now)  # thinks 3 more
    link = fakes.Link(vehicle)
    with pytest.raises(r.TransferProtocolError, match="requested item 4 of a 4-item upload"):
        MissionClient(link, FAST).upload(fakes.waypoints(4))
    assert link.sent[-1].get_type() == "MISSION_ACK" and link.sent[-1].type == 13


@pytest.mark.parametrize(
    ("dz", "ok"), [(0.004, True), (-0.009, True), (0.02, False), (-0.5, False)]
)
def test_altitude_tolerance_of_the_read_back(fakes, dz, ok):
    """A vehicle storing altitudes off by dz passes verification only within 1 cm."""
    vehicle = fakes.Vehicle(alter=lambda it: replace(it, z=it.z + dz))
    client = MissionClient(fakes.Link(vehicle), FAST)
    if ok:
        client.upload_verified(fakes.waypoints(6))
    else:
        with pytest.raises(UploadFailed) as info:
            client.upload_verified(fakes.waypoints(6))
        assert isinstance(info.value.cause, r.MissionMismatch) and " z:" in str(info.value)


def test_mismatch_names_item_and_field_after_all_attempts(fakes):
    """A vehicle changing param2 of item 2 fails every attempt; the error names item and field."""
    vehicle = fakes.Vehicle(
        alter=lambda it: replace(it, param2=it.param2 + 0.5) if it.seq == 2 else it
    )
    items = fakes.waypoints(5)
    with pytest.raises(UploadFailed) as info:
        MissionClient(fakes.Link(vehicle), TransferParams(attempts=2)).upload_verified(items)
    expected = f"item 2 param2: sent {items[2].param2:g}, read back {items[2].param2 + 0.5:g}"
    assert info.value.attempts == 2 and expected in str(info.value)


def test_skip_home_item_ignores_item_zero(fakes):
    """With skip_home_item, an ArduPilot-like vehicle putting its home at item 0 still verifies."""
    home = MissionItem.at(0, 16, 10.0, 20.0, 500.0)
    vehicle = fakes.Vehicle(alter=lambda it: replace(home, seq=0) if it.seq == 0 else it)
    items = fakes.waypoints(5)
    MissionClient(
        fakes.Link(vehicle), TransferParams(skip_home_item=True, attempts=1)
    ).upload_verified(items)
    with pytest.raises(UploadFailed):
        MissionClient(fakes.Link(vehicle), FAST).upload_verified(items)


def test_lossy_download_rerequests_and_keeps_order(fakes):
    """Downloads over a lossy, duplicating, reordering link return the stored items in order."""
    for seed in range(20):
        stored = fakes.waypoints(40, seed=seed)
        vehicle = fakes.Vehicle(stored={0: stored, 1: [], 2: []})
        link = fakes.Link(vehicle, seed=seed, loss=0.2, duplicate=0.1, reorder=0.1)
        try:
            got = MissionClient(link, TransferParams(retries=8)).download()
        except r.TransferTimeout:
            continue
        assert same_items(got, stored) and [it.seq for it in got] == list(range(40))


def test_clear_verifies_by_download(fakes):
    """A clear is checked by reading back: a vehicle that ACKs but keeps items is caught."""
    vehicle = fakes.Vehicle(stored={0: fakes.waypoints(3), 1: [], 2: []})
    MissionClient(fakes.Link(vehicle), FAST).clear()
    assert vehicle.stored[0] == []
    liar = fakes.Vehicle(stored={0: fakes.waypoints(3), 1: [], 2: []}, ack_clear_only=True)
    with pytest.raises(r.MissionMismatch, match="still 3 items"):
        MissionClient(fakes.Link(liar), FAST).clear()


def test_empty_upload_is_a_clear_with_count_zero_fallback(fakes):
    """Zero items: MISSION_CLEAR_ALL; a vehicle refusing the clear gets MISSION_COUNT 0 instead."""
    for refuse in (False, True):
        result = mavlink.MAV_MISSION_DENIED if refuse else mavlink.MAV_MISSION_ACCEPTED
        vehicle = fakes.Vehicle(stored={0: fakes.waypoints(4), 1: [], 2: []}, clear_result=result)
        link = fakes.Link(vehicle)
        out = MissionClient(link, FAST).upload_verified([])
        assert out.count == 0 and vehicle.stored[0] == []
        counts = [m.count for m in link.sent if m.get_type() == "MISSION_COUNT"]
        assert counts == ([0] if refuse else [])


def test_clear_all_types(fakes):
    """MISSION_CLEAR_ALL with type ALL empties mission, fence and rally."""
    vehicle = fakes.Vehicle(
        stored={0: fakes.waypoints(3), 1: fakes.waypoints(4, mission_type=1), 2: []}
    )
    MissionClient(fakes.Link(vehicle), FAST).clear(255)
    assert vehicle.stored == {0: [], 1: [], 2: []}


def test_set_current_by_command_and_by_legacy_message(fakes, clock):
    """Set current works at once on vehicles with and without the command (both are sent)."""
    for supports in (True, False):
        vehicle = fakes.Vehicle(
            stored={0: fakes.waypoints(6), 1: [], 2: []}, supports_set_current_command=supports
        )
        link = fakes.Link(vehicle, clock)
        t0 = clock.monotonic()
        MissionClient(link, FAST).set_current(4)
        assert vehicle.current == 4
        assert clock.monotonic() - t0 < FAST.timeout  # no timeout waited out
        assert {"COMMAND_LONG", "MISSION_SET_CURRENT"} <= {m.get_type() for m in link.sent}


def test_set_current_refused_by_command(fakes):
    """A vehicle denying the command for a missing item gives an error naming the operation."""
    vehicle = fakes.Vehicle(stored={0: fakes.waypoints(2), 1: [], 2: []})
    with pytest.raises(LinkError, match="set current item 7 refused"):
        MissionClient(fakes.Link(vehicle), FAST).set_current(7)


def test_set_current_out_of_range_reports_statustext(fakes):
    """A legacy set-current the vehicle rejects (STATUSTEXT) is an error with the vehicle's text."""
    vehicle = fakes.Vehicle(
        stored={0: fakes.waypoints(2), 1: [], 2: []}, supports_set_current_command=False
    )
    with pytest.raises(LinkError, match="Unknown Mission seq id"):
        MissionClient(fakes.Link(vehicle), FAST).set_current(7)


def test_start_mission_ack_results(fakes, clock):
    """MISSION_START: ACCEPTED passes, DENIED is a CommandError, no ACK resends confirmation+1."""
    ok = fakes.Vehicle()
    MissionClient(fakes.Link(ok), FAST).start()
    assert ok.commands[0].command == mavlink.MAV_CMD_MISSION_START
    denied = fakes.Vehicle(
        command_result={mavlink.MAV_CMD_MISSION_START: mavlink.MAV_RESULT_DENIED}
    )
    with pytest.raises(r.CommandError, match="denied"):
        MissionClient(fakes.Link(denied), FAST).start()
    mute = fakes.Vehicle(command_result={mavlink.MAV_CMD_MISSION_START: -1})
    with pytest.raises(r.TransferTimeout, match="COMMAND_ACK"):
        MissionClient(fakes.Link(mute, clock), TransferParams(retries=3)).start()
    assert [m.confirmation for m in mute.commands] == [0, 1, 2, 3]


def test_upload_rejects_unnumbered_items(fakes):
    """Items whose seq is not 0..n-1, or of another mission type, are refused before sending."""
    items = fakes.waypoints(3)
    with pytest.raises(ValueError, match="renumber"):
        MissionClient(fakes.Link(fakes.Vehicle()), FAST).upload([items[1], items[0]])
    with pytest.raises(ValueError, match="mission_type"):
        MissionClient(fakes.Link(fakes.Vehicle()), FAST).upload(items, 1)


@pytest.mark.parametrize(
    ("kwargs", "pattern"),
    [
        ({"timeout": 0}, "timeout"),
        ({"item_timeout": -1}, "item_timeout"),
        ({"retries": -1}, "retries"),
        ({"attempts": 0}, "attempts"),
        ({"alt_tolerance": -0.1}, "alt_tolerance"),
    ],
)
def test_transfer_params_validate(kwargs, pattern):
    """TransferParams refuses values outside their range, naming the field."""
    with pytest.raises(ParameterError, match=pattern):
        TransferParams(**kwargs)


def test_download_wait_adapts_to_a_fast_link(fakes, clock):
    """On a 10 ms round trip the item wait shrinks well below 250 ms, so losses cost less."""
    stored = fakes.waypoints(60, seed=9)
    vehicle = fakes.Vehicle(stored={0: stored, 1: [], 2: []})
    link = fakes.Link(vehicle, clock, seed=3, loss=0.2, latency=0.005)
    machine = DownloadMachine(0, (1, 1), link.name, 1.5, 0.25, 8)
    run_exchange(machine, link)
    assert same_items(machine.items, stored)
    assert machine.rerequests > 0 and machine.rto < 0.1


def test_download_wait_grows_on_a_slow_link(fakes, clock):
    """On a 300 ms round trip (a slow radio) items are not all requested twice."""
    stored = fakes.waypoints(30, seed=10)
    vehicle = fakes.Vehicle(stored={0: stored, 1: [], 2: []})
    link = fakes.Link(vehicle, clock, latency=0.15)
    machine = DownloadMachine(0, (1, 1), link.name, 1.5, 0.25, 5)
    run_exchange(machine, link)
    assert same_items(machine.items, stored)
    assert machine.rerequests <= 2 and machine.rto > 0.3
