"""fleet.json: the keys other tools read, planned times per item, and a round trip."""

from __future__ import annotations

import json
import math
from datetime import UTC, datetime, timedelta

import pytest

from mission_export.export import ExportParams, export_fleet
from mission_export.manifest import read_manifest
from mission_export.qgc_plan import read_qgc_plan
from mission_export.sampling import SamplingParams
from mission_export.wpl import read_wpl, upload_items

START = datetime(2025, 6, 1, 10, 0, 0, tzinfo=UTC)


@pytest.fixture
def exported(tmp_path, hand_plan):
    """The hand plan exported for ArduPilot with NAV_DELAY sync."""
    sampling = SamplingParams(firmware="ardupilot", sync="delays", start_utc=START)
    export_fleet(hand_plan, tmp_path / "out", ExportParams(sampling=sampling, sysids={2: 12}))
    return tmp_path / "out"


def test_top_level_keys(exported, hand_plan):
    """Format, version, scenario, origin, start time, options, zones and one entry per UAV."""
    doc = read_manifest(exported / "fleet.json").document
    assert (doc["format"], doc["version"]) == ("gcsplan-fleet", 1)
    assert doc["scenario"] == hand_plan.scenario.name and doc["origin"] == dict(
        hand_plan.scenario.origin
    )
    assert doc["mission_start_utc"] == "2025-06-01T10:00:00Z"
    assert (doc["firmware"], doc["sync"], doc["alt_frame"]) == ("ardupilot", "delays", "relative")
    assert doc["attribution"] == hand_plan.scenario.attribution
    assert doc["files"] == {"routes": "routes.geojson", "plan": "plan.json"}
    assert [u["id"] for u in doc["uavs"]] == [1, 2, 3]
    assert doc["zones"][0]["son"] == 1 and [f["uav"] for f in doc["zones"][0]["fathers"]] == [2, 3]


def test_per_uav_entries_match_the_files(exported, hand_plan):
    """sysid, home, files, roles, and one planned time per uploaded item, in time order."""
    man = read_manifest(exported / "fleet.json")
    assert [u.sysid for u in man.uavs] == [1, 12, 3]
    roles = {u.id: u.raw["roles"]["Z1"] for u in man.uavs}
    assert roles[1]["role"] == "son" and roles[2] == {
        "role": "father",
        "mode": "hover",
        "entry": hand_plan.zone("Z1").entry,
        "exit": hand_plan.zone("Z1").exit,
    }
    for u in man.uavs:
        for kind in ("plan", "waypoints", "setpoints"):
            assert man.file(u.id, kind).is_file()
        qgc = read_qgc_plan(man.file(u.id, "plan"))
        assert (round(u.home_lat * 1e7), round(u.home_lon * 1e7)) == qgc.home_e7
        uploaded = upload_items(read_wpl(man.file(u.id, "waypoints")), "ardupilot")
        assert [(s, c) for s, c, *_ in u.item_times] == [(i.seq, i.command) for i in uploaded]
        arr = [a for _, _, a, _, _ in u.item_times]
        dep = [d for _, _, _, d, _ in u.item_times]
        assert all(d >= a for a, d in zip(arr, dep, strict=True))
        assert all(b >= a - 1e-9 for a, b in zip(dep, arr[1:], strict=False))
        assert u.item_times[0][4] == "home" and u.item_times[-1][4] == "land"
        assert u.raw["flight_time_s"] == arr[-1]


def test_sync_points_name_their_items(exported, hand_plan):
    """Each sync point names the zone point and its NAV_DELAY, released on the floored second."""
    man = read_manifest(exported / "fleet.json")
    z = hand_plan.zone("Z1")
    for u in man.uavs:
        (sp,) = u.sync_points
        label = u.item_times[sp.seq][4]
        assert ("father Z1" in label) if sp.mode == "hover" else ("entry Z1" in label), label
        assert u.item_times[sp.delay_seq][1] == 93 and sp.delay_seq == sp.seq + 1
        released = START + timedelta(seconds=math.floor(z.entry))
        assert sp.release == math.floor(z.entry)
        assert sp.delay_until_utc == released.strftime("%Y-%m-%dT%H:%M:%SZ")
        assert sp.arrival <= sp.release - 1.0


def test_round_trip(exported):
    """The document read back equals the JSON on disk."""
    man = read_manifest(exported / "fleet.json")
    assert man.document == json.loads((exported / "fleet.json").read_text())
