"""QGroundControl .plan: the layout QGroundControl and MAVSDK need, and an exact round trip."""

from __future__ import annotations

import json
import math
from dataclasses import astuple

import pytest

from mission_export.qgc_plan import plan_document, read_qgc_plan, write_qgc_plan
from mission_export.sampling import SamplingParams, fleet_missions


def key(item):
    """An item as a tuple in which NaN compares equal to NaN."""
    return tuple("nan" if isinstance(v, float) and math.isnan(v) else v for v in astuple(item))


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("firmware", ["px4", "ardupilot"])
@pytest.mark.parametrize("alt_frame", ["relative", "amsl"])
def test_round_trip_exact(tmp_path, make_hand_plan, seed, firmware, alt_frame):
    """Reading a written .plan gives back the items, home and fence bit for bit."""
    plan = make_hand_plan(seed)
    for m in fleet_missions(plan, SamplingParams(firmware=firmware, alt_frame=alt_frame)):
        path = write_qgc_plan(tmp_path / f"u{m.uav}.plan", m)
        back = read_qgc_plan(path)
        assert [key(i) for i in back.items] == [key(i) for i in m.mission_items]
        assert [key(i) for i in back.upload_items()] == [key(i) for i in m.items]
        assert [key(i) for i in back.fence] == [key(i) for i in m.fence_items]
        assert back.home_e7 == m.home_e7 and back.home_alt_amsl == m.home_alt_amsl
        assert back.firmware == firmware and back.rally == ()


def test_layout_has_what_qgc_requires(hand_plan):
    """Top-level, mission, geoFence and rallyPoints blocks with the versions and keys QGC reads."""
    m = fleet_missions(hand_plan, SamplingParams())[0]
    doc = plan_document(m)
    assert (doc["fileType"], doc["version"], doc["groundStation"]) == ("Plan", 1, "QGroundControl")
    mission = doc["mission"]
    assert mission["version"] == 2 and mission["firmwareType"] == 12 and mission["vehicleType"] == 2
    assert mission["cruiseSpeed"] == hand_plan.scenario.cruise_speed
    assert len(mission["plannedHomePosition"]) == 3
    assert doc["rallyPoints"] == {"points": [], "version": 2}
    assert doc["geoFence"]["version"] == 2 and doc["geoFence"]["circles"] == []
    for poly in doc["geoFence"]["polygons"]:
        assert poly["inclusion"] is False and poly["version"] == 1 and len(poly["polygon"]) >= 3
    for n, item in enumerate(mission["items"], start=1):
        assert item["type"] == "SimpleItem" and item["autoContinue"] is True
        assert item["doJumpId"] == n and len(item["params"]) == 7
        positional = item["command"] in (16, 21, 22)
        assert ("AltitudeMode" in item) == positional
        if positional:
            assert item["AltitudeMode"] == 1 and item["AMSLAltAboveTerrain"] is None
            assert item["Altitude"] == item["params"][6]
            assert item["params"][3] is None  # PX4: NaN yaw ("keep heading mode") is null
    json.dumps(doc, allow_nan=False)  # no NaN anywhere


def test_home_is_never_an_item(hand_plan):
    """ArduPilot's home is plannedHomePosition, not an item; firmwareType 3."""
    m = fleet_missions(hand_plan, SamplingParams(firmware="ardupilot"))[1]
    doc = plan_document(m)
    assert doc["mission"]["firmwareType"] == 3
    assert len(doc["mission"]["items"]) == len(m.items) - 1
    assert doc["mission"]["items"][0]["command"] == 22
    lat, lon, alt = doc["mission"]["plannedHomePosition"]
    assert round(lat * 1e7) == m.items[0].x and round(lon * 1e7) == m.items[0].y
    assert alt == pytest.approx(hand_plan.scenario.ground_alt_amsl + hand_plan.uav(2).home[2])


def test_amsl_altitudes(hand_plan):
    """--alt-frame amsl: frame 0, AltitudeMode 2, altitude = ground altitude + height."""
    m = fleet_missions(hand_plan, SamplingParams(alt_frame="amsl"))[0]
    doc = plan_document(m)
    target = next(w for w in hand_plan.uav(1).waypoints if w.kind == "target")
    items = [i for i in doc["mission"]["items"] if i["command"] == 16]
    assert {i["frame"] for i in items} == {0} and {i["AltitudeMode"] for i in items} == {2}
    served = next(i for i in items if i["params"][0] > 0)
    assert served["Altitude"] == pytest.approx(
        hand_plan.scenario.ground_alt_amsl + target.enu[2], abs=1e-4
    )
