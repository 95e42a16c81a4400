"""routes.geojson: layers, lon/lat order, OpenStreetMap attribution, and a round trip."""

from __future__ import annotations

from collections import Counter

import numpy as np
import pytest

from mission_export.geojson import read_routes, routes_document, write_routes
from mission_export.sampling import SamplingParams, fleet_missions


def _doc(plan):
    return routes_document(plan, fleet_missions(plan, SamplingParams()))


def test_layers_and_counts(hand_plan):
    """One trajectory and mission line per UAV, a point per positioned item, zones, obstacles."""
    missions = fleet_missions(hand_plan, SamplingParams())
    doc = routes_document(hand_plan, missions)
    layers = Counter(f["properties"]["layer"] for f in doc["features"])
    positioned = sum(1 for m in missions for it in m.items if it.command in (16, 21, 22))
    assert layers == {
        "trajectory": 3,
        "mission": 3,
        "waypoint": positioned,
        "zone": 2,
        "obstacle": 3,
        "target": 2,
    }
    building = next(f for f in doc["features"] if f["properties"].get("id") == "B1")
    assert len(building["geometry"]["coordinates"]) == 2  # exterior ring and its hole
    assert building["properties"]["ceiling_m"] == 25.0


def test_positions_are_lon_lat(hand_plan):
    """Points are [lon, lat]: a target lands where LocalFrame puts it."""
    doc = _doc(hand_plan)
    frame = hand_plan.scenario.frame
    for f in doc["features"]:
        if f["properties"]["layer"] == "target":
            lat, lon, _ = frame.to_geodetic(
                np.array(hand_plan.scenario.targets[f["properties"]["id"]])
            )
            assert f["geometry"]["coordinates"] == pytest.approx([float(lon), float(lat)], abs=1e-8)


def test_attribution_when_the_plan_carries_one(make_hand_plan):
    """With OSM data every feature and the collection say so; without, nobody claims it."""
    doc = _doc(make_hand_plan(0))
    assert doc["attribution"] == "© OpenStreetMap contributors"
    assert all(f["properties"]["attribution"] == doc["attribution"] for f in doc["features"])
    bare = _doc(make_hand_plan(0, attribution=None))
    assert "attribution" not in bare
    assert not any("attribution" in f["properties"] for f in bare["features"])


def test_round_trip(tmp_path, hand_plan):
    """Reading the written file gives the same document."""
    doc = _doc(hand_plan)
    assert read_routes(write_routes(tmp_path / "r.geojson", doc)) == doc
