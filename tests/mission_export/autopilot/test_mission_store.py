"""The vehicle side of the mission protocol, driven message by message on a virtual clock."""

from __future__ import annotations

import logging
import math
from dataclasses import replace

import numpy as np
import pytest

from gcsplan.geodesy import deg_to_e7
from mission_export.autopilot.flavours import ARDUPILOT, PX4
from mission_export.autopilot.mission_store import MissionStore, StoreParams
from mission_export.clock import VirtualClock
from mission_export.items import MavCmd, MavFrame, MissionItem, MissionType
from mission_export.link.mav import mavlink as M

GCS = (255, 190)
OTHER = (250, 1)
LOG = logging.getLogger("test.store")


class Peer:
    """A scripted ground side: builds messages 'from' a sysid/compid and collects replies."""

    def __init__(self, params: StoreParams) -> None:
        self.out: list = []
        self.clock = VirtualClock()
        self.store = MissionStore(params, self.out.append, LOG)
        self._enc = {src: M.MAVLink(None, *src) for src in (GCS, OTHER)}

    def send(self, msg, src=GCS) -> None:
        # Pack and parse like the wire does, so the store sees real decoded messages.
        buf = msg.pack(self._enc[src])
        decoded = M.MAVLink(None).parse_buffer(buf)[0]
        self.store.handle(decoded, self.clock.monotonic())

    def take(self) -> list:
        out, self.out[:] = list(self.out), []
        return out

    def count(self, n, mtype=0, src=GCS):
        self.send(M.MAVLink_mission_count_message(1, 1, n, mtype), src)

    def item(self, it: MissionItem, src=GCS):
        self.send(
            M.MAVLink_mission_item_int_message(
                1,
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
            ),
            src,
        )

    def upload(self, items, mtype=0):
        """Answer every request until an ACK; return the ACK result."""
        self.count(len(items), mtype)
        for _ in range(10 * len(items) + 10):
            replies = self.take()
            acks = [m for m in replies if m.get_type() == "MISSION_ACK"]
            if acks:
                return acks[-1].type
            reqs = [
                m for m in replies if m.get_type() in ("MISSION_REQUEST_INT", "MISSION_REQUEST")
            ]
            assert reqs, f"no request or ACK: {replies}"
            self.item(items[reqs[-1].seq])
        raise AssertionError("upload did not finish")


def wp(seq, north=0.0, east=0.0, alt=10.0, mtype=0, **kw) -> MissionItem:
    """A NAV_WAYPOINT near Helsinki, offset in metres."""
    lat = 60.17 + north / 111_320.0
    lon = 24.94 + east / 55_400.0
    return replace(
        MissionItem.at(seq, MavCmd.NAV_WAYPOINT, lat, lon, alt, **kw), mission_type=mtype
    )


def mission(n, offset=0.0):
    return [wp(i, north=10.0 * i + offset) for i in range(n)]


def types(msgs):
    return [m.get_type() for m in msgs]


@pytest.mark.parametrize("flavour", [PX4, ARDUPILOT], ids=["px4", "ardupilot"])
def test_upload_stores_exactly_what_was_sent(flavour) -> None:
    """A clean upload is accepted and the store holds the items field for field."""
    peer = Peer(flavour.store)
    items = mission(7)
    assert peer.upload(items) == M.MAV_MISSION_ACCEPTED
    assert peer.store.items() == tuple(items)


def test_vehicle_requests_items_in_order() -> None:
    """After MISSION_COUNT the vehicle asks for 0, then each next seq as items arrive."""
    peer = Peer(StoreParams())
    items = mission(4)
    peer.count(4)
    seen = []
    for it in items:
        (req,) = peer.take()
        assert req.get_type() == "MISSION_REQUEST_INT"
        assert (req.target_system, req.target_component) == GCS
        seen.append(req.seq)
        peer.item(it)
    assert seen == [0, 1, 2, 3]
    assert types(peer.take()) == ["MISSION_ACK"]


def test_re_request_after_timeout() -> None:
    """No item within request_timeout: the same item is requested again, repeatedly."""
    params = StoreParams(request_timeout=0.25, upload_timeout=5.0)
    peer = Peer(params)
    peer.count(3)
    assert [m.seq for m in peer.take()] == [0]
    peer.item(mission(3)[0])
    assert [m.seq for m in peer.take()] == [1]
    for _ in range(4):
        peer.clock.advance(0.1)
        peer.store.poll(peer.clock.monotonic())
        assert peer.take() == []
        peer.clock.advance(0.16)
        peer.store.poll(peer.clock.monotonic())
        assert [(m.get_type(), m.seq) for m in peer.take()] == [("MISSION_REQUEST_INT", 1)]


@pytest.mark.parametrize("storage", ["atomic", "in-place"])
def test_partial_upload_times_out(storage: str) -> None:
    """An upload that stops half-way is abandoned after upload_timeout; atomic keeps the old."""
    params = StoreParams(storage=storage, upload_timeout=5.0, cancel_ack_on_timeout=True)
    peer = Peer(params)
    old, new = mission(6), mission(4, offset=1000.0)
    assert peer.upload(old) == M.MAV_MISSION_ACCEPTED
    peer.count(4)
    for it in new[:2]:
        peer.take()
        peer.item(it)
    peer.take()
    for _ in range(60):
        peer.clock.advance(0.1)
        peer.store.poll(peer.clock.monotonic())
    replies = peer.take()
    acks = [m for m in replies if m.get_type() == "MISSION_ACK"]
    assert [a.type for a in acks] == [M.MAV_MISSION_OPERATION_CANCELLED]
    assert peer.store.upload is None
    if storage == "atomic":
        assert peer.store.items() == tuple(old)
    else:  # truncated to the new count, first two replaced
        assert peer.store.items() == (new[0], new[1], old[2], old[3])


@pytest.mark.parametrize("seed", range(12))
def test_in_place_interrupted_upload_matches_reference(seed: int) -> None:
    """In-place after an interruption at item k: new[:k] + old[k:count], for random sizes."""
    rng = np.random.default_rng(seed)
    n_old, n_new = int(rng.integers(1, 12)), int(rng.integers(1, 12))
    k = int(rng.integers(0, n_new))
    peer = Peer(replace(ARDUPILOT.store, storage="in-place"))
    old, new = mission(n_old), mission(n_new, offset=500.0)
    assert peer.upload(old) == M.MAV_MISSION_ACCEPTED
    peer.store.force_nack(M.MAV_MISSION_ERROR, at_seq=k)
    assert peer.upload(new) == M.MAV_MISSION_ERROR
    reference = [*new[:k], *old[k : min(n_old, n_new)]]
    assert list(peer.store.items()) == reference


@pytest.mark.parametrize("seed", range(6))
def test_atomic_interrupted_upload_keeps_old(seed: int) -> None:
    """Atomic: a NACK at any item leaves the previous mission exactly as it was."""
    rng = np.random.default_rng(seed)
    n_new = int(rng.integers(1, 10))
    peer = Peer(StoreParams(storage="atomic"))
    old, new = mission(5), mission(n_new, offset=300.0)
    peer.upload(old)
    peer.store.force_nack(M.MAV_MISSION_DENIED, at_seq=int(rng.integers(0, n_new)))
    assert peer.upload(new) == M.MAV_MISSION_DENIED
    assert peer.store.items() == tuple(old)


def test_forced_nack_at_count_and_only_once() -> None:
    """force_nack without a seq refuses the MISSION_COUNT, once; the next upload works."""
    peer = Peer(StoreParams())
    peer.store.force_nack(M.MAV_MISSION_NO_SPACE)
    assert peer.upload(mission(2)) == M.MAV_MISSION_NO_SPACE
    assert peer.store.items() == ()
    assert peer.upload(mission(2)) == M.MAV_MISSION_ACCEPTED


def test_too_many_items_no_space() -> None:
    """A MISSION_COUNT above max_items gets MAV_MISSION_NO_SPACE and nothing changes."""
    peer = Peer(StoreParams(max_items=5))
    peer.upload(mission(3))
    peer.count(6)
    (ack,) = peer.take()
    assert ack.get_type() == "MISSION_ACK" and ack.type == M.MAV_MISSION_NO_SPACE
    assert len(peer.store.items()) == 3


LAT, LON = 60.17, 24.94


@pytest.mark.parametrize(
    ("item", "result"),
    [
        (
            MissionItem.at(0, MavCmd.NAV_WAYPOINT, LAT, LON, 10, frame=MavFrame.LOCAL_NED),
            M.MAV_MISSION_UNSUPPORTED_FRAME,
        ),
        (
            MissionItem.at(0, MavCmd.NAV_WAYPOINT, LAT, LON, 10, frame=MavFrame.GLOBAL_TERRAIN_ALT),
            M.MAV_MISSION_UNSUPPORTED_FRAME,
        ),
        (MissionItem.at(0, 31, LAT, LON, 10), M.MAV_MISSION_UNSUPPORTED),  # LOITER_TO_ALT
        (
            MissionItem.at(0, MavCmd.FENCE_CIRCLE_INCLUSION, LAT, LON, 10, param1=50),
            M.MAV_MISSION_UNSUPPORTED,
        ),
        (
            MissionItem.at(0, MavCmd.NAV_WAYPOINT, LAT, LON, 10, param1=-1),
            M.MAV_MISSION_INVALID_PARAM1,
        ),
        (
            MissionItem.at(0, MavCmd.NAV_WAYPOINT, LAT, LON, 10, param2=-3),
            M.MAV_MISSION_INVALID_PARAM2,
        ),
        (
            MissionItem(0, MavFrame.GLOBAL_RELATIVE_ALT, MavCmd.NAV_WAYPOINT, x=950_000_000),
            M.MAV_MISSION_INVALID_PARAM5_X,
        ),
        (
            MissionItem(0, MavFrame.GLOBAL_RELATIVE_ALT, MavCmd.NAV_WAYPOINT, y=-1_900_000_000),
            M.MAV_MISSION_INVALID_PARAM6_Y,
        ),
        (MissionItem.at(0, MavCmd.NAV_WAYPOINT, LAT, LON, math.nan), M.MAV_MISSION_INVALID_PARAM7),
        (
            MissionItem(0, MavFrame.MISSION, MavCmd.DO_CHANGE_SPEED, param1=1, param2=500),
            M.MAV_MISSION_INVALID_PARAM2,
        ),
        (
            MissionItem(0, MavFrame.MISSION, MavCmd.DO_CHANGE_SPEED, param1=7, param2=5),
            M.MAV_MISSION_INVALID_PARAM1,
        ),
        (
            MissionItem(0, MavFrame.MISSION, MavCmd.NAV_DELAY, param1=-1, param2=24),
            M.MAV_MISSION_INVALID_PARAM2,
        ),
        (
            MissionItem(0, MavFrame.MISSION, MavCmd.NAV_DELAY, param1=-1, param2=1, param3=61),
            M.MAV_MISSION_INVALID_PARAM3,
        ),
        (
            MissionItem(0, MavFrame.MISSION, MavCmd.NAV_DELAY, param1=-1, param4=2.5),
            M.MAV_MISSION_INVALID_PARAM4,
        ),
        (
            MissionItem(0, MavFrame.MISSION, MavCmd.NAV_DELAY, param1=-3),
            M.MAV_MISSION_INVALID_PARAM1,
        ),
        (
            MissionItem.at(0, MavCmd.NAV_LOITER_TIME, LAT, LON, 10, param1=-5),
            M.MAV_MISSION_INVALID_PARAM1,
        ),
    ],
)
def test_bad_item_gets_its_result(item: MissionItem, result: int) -> None:
    """Each kind of bad item is refused with its own MAV_MISSION_RESULT; the upload ends."""
    peer = Peer(StoreParams())
    assert peer.upload([item, wp(1)]) == result
    assert peer.store.upload is None
    assert peer.store.items() == ()


@pytest.mark.parametrize(
    "item",
    [
        MissionItem(
            0, MavFrame.MISSION, MavCmd.NAV_DELAY, param1=-1, param2=-1, param3=30, param4=0
        ),
        MissionItem(0, MavFrame.MISSION, MavCmd.DO_CHANGE_SPEED, param1=1, param2=-1),
        MissionItem(0, MavFrame.GLOBAL_RELATIVE_ALT, MavCmd.NAV_RETURN_TO_LAUNCH),
        MissionItem.at(0, MavCmd.NAV_WAYPOINT, LAT, LON, 10, param4=math.nan),
        MissionItem(0, MavFrame.GLOBAL_RELATIVE_ALT, MavCmd.NAV_LAND),
    ],
)
def test_valid_edge_items_accepted(item: MissionItem) -> None:
    """Items at the edge of validity (any-hour delay, no-change speed, NaN yaw) are accepted."""
    peer = Peer(StoreParams())
    assert peer.upload([item]) == M.MAV_MISSION_ACCEPTED


def test_fence_items_in_their_own_list() -> None:
    """A fence upload goes to the fence list and leaves the mission alone, and vice versa."""
    peer = Peer(StoreParams())
    lat, lon = 60.17, 24.94
    fence = [
        replace(
            MissionItem.at(
                i,
                MavCmd.FENCE_POLYGON_VERTEX_INCLUSION,
                lat + d[0],
                lon + d[1],
                0,
                frame=MavFrame.GLOBAL,
                param1=4,
            ),
            mission_type=1,
        )
        for i, d in enumerate([(0, 0), (0.001, 0), (0.001, 0.001), (0, 0.001)])
    ]
    peer.upload(mission(3))
    assert peer.upload(fence, mtype=MissionType.FENCE) == M.MAV_MISSION_ACCEPTED
    assert peer.store.items(MissionType.FENCE) == tuple(fence)
    assert len(peer.store.items()) == 3
    bad = replace(fence[0], param1=2)
    assert peer.upload([bad, *fence[1:3]], mtype=1) == M.MAV_MISSION_INVALID_PARAM1


def test_out_of_sequence_ignored_px4_style() -> None:
    """PX4 style: an unexpected seq is dropped and the expected item re-requested at once."""
    peer = Peer(StoreParams(out_of_sequence="ignore"))
    items = mission(4)
    peer.count(4)
    peer.take()
    peer.item(items[0])
    peer.take()
    peer.item(items[2])  # skipped ahead
    assert [(m.get_type(), m.seq) for m in peer.take()] == [("MISSION_REQUEST_INT", 1)]
    peer.item(items[0])  # old duplicate: silently dropped
    assert peer.take() == []
    for it in items[1:]:
        peer.item(it)
    assert [m.get_type() for m in peer.take()] == [*["MISSION_REQUEST_INT"] * 2, "MISSION_ACK"]
    assert peer.store.items() == tuple(items)


def test_out_of_sequence_nacked_ardupilot_style() -> None:
    """ArduPilot style: MISSION_ACK INVALID_SEQUENCE, and the upload can still finish."""
    peer = Peer(replace(ARDUPILOT.store, storage="atomic"))
    items = mission(3)
    peer.count(3)
    peer.take()
    peer.item(items[1])
    (ack,) = peer.take()
    assert ack.get_type() == "MISSION_ACK" and ack.type == M.MAV_MISSION_INVALID_SEQUENCE
    peer.item(items[0])
    peer.take()
    peer.item(items[1])
    peer.take()
    peer.item(items[2])
    assert [m.type for m in peer.take()] == [M.MAV_MISSION_ACCEPTED]
    assert peer.store.items() == tuple(items)


def test_item_beyond_count_is_invalid_sequence() -> None:
    """An item with seq >= the announced count ends the upload with INVALID_SEQUENCE."""
    peer = Peer(StoreParams())
    peer.count(2)
    peer.take()
    peer.item(wp(5))
    assert [m.type for m in peer.take()] == [M.MAV_MISSION_INVALID_SEQUENCE]


def test_lost_final_ack_is_repeated() -> None:
    """After a complete upload, the last item sent again gets MISSION_ACK ACCEPTED again."""
    peer = Peer(StoreParams())
    items = mission(3)
    assert peer.upload(items) == M.MAV_MISSION_ACCEPTED
    peer.item(items[-1])
    assert [(m.get_type(), m.type) for m in peer.take()] == [
        ("MISSION_ACK", M.MAV_MISSION_ACCEPTED)
    ]
    peer.item(items[0])  # not the last one: no upload in progress
    assert [m.type for m in peer.take()] == [M.MAV_MISSION_ERROR]


def test_repeated_count_px4_and_restart_ardupilot() -> None:
    """A second MISSION_COUNT: PX4 re-requests item 0; ArduPilot restarts from 0."""
    px4 = Peer(PX4.store)
    px4.count(3)
    px4.take()
    px4.count(3)
    assert [(m.get_type(), m.seq) for m in px4.take()] == [("MISSION_REQUEST_INT", 0)]
    px4.item(wp(0))
    px4.take()
    px4.count(3)
    assert [m.type for m in px4.take()] == [M.MAV_MISSION_ERROR]

    apm = Peer(ARDUPILOT.store)
    apm.count(3)
    apm.take()
    apm.item(wp(0))
    apm.take()
    apm.count(2)
    assert [(m.get_type(), m.seq) for m in apm.take()] == [("MISSION_REQUEST_INT", 0)]
    assert apm.upload(mission(2)) == M.MAV_MISSION_ACCEPTED


def test_other_partner_denied_during_upload() -> None:
    """While one ground station uploads, another one's COUNT, items and list are denied."""
    peer = Peer(StoreParams())
    peer.count(3)
    peer.take()
    peer.count(2, src=OTHER)
    peer.item(wp(0), src=OTHER)
    peer.send(M.MAVLink_mission_request_list_message(1, 1, 0), src=OTHER)
    replies = peer.take()
    assert [(m.type, m.target_system) for m in replies] == [(M.MAV_MISSION_DENIED, OTHER[0])] * 3
    assert peer.store.upload is not None and peer.store.upload.partner == GCS


def test_count_zero_clears() -> None:
    """Uploading an empty list clears that mission type, as mavlink.io says."""
    peer = Peer(StoreParams())
    peer.upload(mission(3))
    peer.count(0)
    assert [m.type for m in peer.take()] == [M.MAV_MISSION_ACCEPTED]
    assert peer.store.items() == ()


def test_download_answers_count_and_items() -> None:
    """MISSION_REQUEST_LIST gives the count; MISSION_REQUEST_INT each item; out of range NACKs."""
    peer = Peer(StoreParams())
    items = mission(3)
    peer.upload(items)
    peer.send(M.MAVLink_mission_request_list_message(1, 1, 0))
    (count,) = peer.take()
    assert count.get_type() == "MISSION_COUNT" and count.count == 3
    for it in items:
        peer.send(M.MAVLink_mission_request_int_message(1, 1, it.seq, 0))
        (got,) = peer.take()
        assert got.get_type() == "MISSION_ITEM_INT"
        assert (got.seq, got.x, got.y, got.z, got.command) == (it.seq, it.x, it.y, it.z, it.command)
        assert got.current == int(it.seq == 0)
    peer.send(M.MAVLink_mission_request_int_message(1, 1, 3, 0))
    assert [m.type for m in peer.take()] == [M.MAV_MISSION_INVALID_SEQUENCE]


@pytest.mark.parametrize(
    ("reply", "expected"), [("int", "MISSION_ITEM_INT"), ("float", "MISSION_ITEM")]
)
def test_legacy_request_answered(reply: str, expected: str) -> None:
    """A legacy MISSION_REQUEST is answered with MISSION_ITEM_INT (spec) or MISSION_ITEM (PX4)."""
    peer = Peer(StoreParams(legacy_reply=reply))
    it = wp(0, north=123.0, east=-45.0)
    peer.upload([it])
    peer.send(M.MAVLink_mission_request_message(1, 1, 0, 0))
    (got,) = peer.take()
    assert got.get_type() == expected
    if expected == "MISSION_ITEM":
        assert deg_to_e7(got.x) == pytest.approx(it.x, abs=2)  # float32 degrees
        assert deg_to_e7(got.y) == pytest.approx(it.y, abs=2)
    else:
        assert (got.x, got.y) == (it.x, it.y)


def test_legacy_item_upload_converted_to_e7() -> None:
    """Items uploaded as legacy MISSION_ITEM (float degrees) are stored as degE7."""
    peer = Peer(StoreParams())
    peer.count(1)
    peer.take()
    peer.send(
        M.MAVLink_mission_item_message(1, 1, 0, 3, 16, 0, 1, 0, 0, 0, 0, 60.25, 25.5, 42.0, 0)
    )
    assert [m.type for m in peer.take()] == [M.MAV_MISSION_ACCEPTED]
    (it,) = peer.store.items()
    assert abs(it.x - 602_500_000) <= 2 and abs(it.y - 255_000_000) <= 2 and it.z == 42.0


def test_legacy_requests_option() -> None:
    """With legacy_requests the vehicle asks for items with MISSION_REQUEST."""
    peer = Peer(StoreParams(legacy_requests=True))
    peer.count(2)
    assert types(peer.take()) == ["MISSION_REQUEST"]
    assert peer.upload(mission(2)) == M.MAV_MISSION_ACCEPTED


def test_clear_all_types() -> None:
    """MISSION_CLEAR_ALL clears one type, or all with MAV_MISSION_TYPE_ALL."""
    peer = Peer(StoreParams())
    peer.upload(mission(2))
    rally = replace(wp(0), command=MavCmd.NAV_RALLY_POINT, mission_type=2)
    assert peer.upload([rally], mtype=MissionType.RALLY) == M.MAV_MISSION_ACCEPTED
    peer.send(M.MAVLink_mission_clear_all_message(1, 1, 0))
    assert [m.type for m in peer.take()] == [M.MAV_MISSION_ACCEPTED]
    assert peer.store.items() == () and len(peer.store.items(MissionType.RALLY)) == 1
    peer.send(M.MAVLink_mission_clear_all_message(1, 1, MissionType.ALL))
    assert [m.type for m in peer.take()] == [M.MAV_MISSION_ACCEPTED]
    assert peer.store.items(MissionType.RALLY) == ()


def test_clear_refused_during_upload_and_while_active() -> None:
    """Clear is denied during an upload, and (ArduPilot) while the mission runs."""
    peer = Peer(StoreParams())
    peer.count(2)
    peer.take()
    peer.send(M.MAVLink_mission_clear_all_message(1, 1, 0))
    assert [m.type for m in peer.take()] == [M.MAV_MISSION_DENIED]
    apm = Peer(replace(ARDUPILOT.store, storage="atomic"))
    apm.store._mission_active = lambda: True
    apm.upload(mission(2))
    apm.send(M.MAVLink_mission_clear_all_message(1, 1, 0))
    assert [m.type for m in apm.take()] == [M.MAV_MISSION_DENIED]
    assert len(apm.store.items()) == 2


def test_ground_cancel_aborts_upload() -> None:
    """A MISSION_ACK with an error from the uploader cancels its upload."""
    peer = Peer(StoreParams())
    peer.upload(mission(2))
    peer.count(3)
    peer.take()
    peer.send(M.MAVLink_mission_ack_message(1, 1, M.MAV_MISSION_OPERATION_CANCELLED, 0))
    assert peer.store.upload is None
    assert len(peer.store.items()) == 2


@pytest.mark.parametrize(
    ("kwargs", "pattern"),
    [
        ({"storage": "copy"}, "storage"),
        ({"max_items": 0}, "max_items"),
        ({"request_timeout": 0}, "request_timeout"),
        ({"out_of_sequence": "drop"}, "out_of_sequence"),
        ({"legacy_reply": "text"}, "legacy_reply"),
    ],
)
def test_store_params_validation(kwargs, pattern) -> None:
    """StoreParams refuses bad values with a message naming the field."""
    with pytest.raises(ValueError, match=pattern):
        StoreParams(**kwargs)
