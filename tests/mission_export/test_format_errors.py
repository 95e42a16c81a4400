"""Broken files under tests/data/formats get one clear FormatError line from our readers."""

from __future__ import annotations

from pathlib import Path

import pytest

from gcsplan.errors import FormatError
from mission_export.geojson import read_routes
from mission_export.manifest import read_manifest
from mission_export.qgc_plan import read_qgc_plan
from mission_export.setpoints import read_setpoints
from mission_export.wpl import read_wpl

DATA = Path(__file__).resolve().parents[1] / "data" / "formats"

CASES = [
    ("plan_bad_json.plan", read_qgc_plan, r"invalid JSON at line \d+ column \d+"),
    ("plan_wrong_version.plan", read_qgc_plan, r"version 2 is not supported \(expected 1\)"),
    ("plan_mission_version.plan", read_qgc_plan, r"mission: version 1 is not supported"),
    ("plan_fence_version.plan", read_qgc_plan, r"geoFence: version 1 is not supported"),
    ("plan_no_rally.plan", read_qgc_plan, r"missing key 'rallyPoints'"),
    ("plan_no_mission.plan", read_qgc_plan, r"missing key 'mission'"),
    ("plan_not_plan.plan", read_qgc_plan, r"fileType is 'GeoFence', expected 'Plan'"),
    (
        "plan_short_params.plan",
        read_qgc_plan,
        r"mission.items\[1\]: 'params' must hold 7 values, got 6",
    ),
    (
        "plan_complex_item.plan",
        read_qgc_plan,
        r"items\[0\]: item type 'ComplexItem' is not supported",
    ),
    ("plan_bad_home.plan", read_qgc_plan, r"plannedHomePosition must be \[lat, lon, alt\]"),
    ("wpl_crlf.waypoints", read_wpl, r"line 1 ends with CR LF; .* LF line ends"),
    ("wpl_short_row.waypoints", read_wpl, r"line 3: expected 12 tab-separated fields, got 11"),
    ("wpl_bad_header.waypoints", read_wpl, r"line 1: expected 'QGC WPL 110', got 'QGC WPL 100'"),
    ("wpl_bad_number.waypoints", read_wpl, r"line 3: longitude 'forty' is not a number"),
    ("wpl_seq_gap.waypoints", read_wpl, r"line 3: seq 2 out of order \(expected 1\)"),
    ("wpl_empty.waypoints", read_wpl, r"no rows after the header"),
    ("setpoints_crlf.csv", read_setpoints, r"line 1 ends with CR \(CRLF\)"),
    ("setpoints_bad_header.csv", read_setpoints, r"line 1: expected the header"),
    (
        "setpoints_short_row.csv",
        read_setpoints,
        r"line 3: expected 11 comma-separated values, got 6",
    ),
    ("setpoints_time_back.csv", read_setpoints, r"line 4: time does not increase"),
    ("fleet_bad_version.json", read_manifest, r"manifest version 7 is not supported"),
    ("fleet_no_uavs.json", read_manifest, r"missing key 'uavs'"),
    ("fleet_missing_file_key.json", read_manifest, r"uavs\[0\].files: missing key 'waypoints'"),
    ("routes_not_collection.geojson", read_routes, r"not a GeoJSON FeatureCollection"),
    ("routes_open_ring.geojson", read_routes, r"features\[0\].geometry: ring 0 must be closed"),
    ("routes_latlon_swapped.geojson", read_routes, r"is not a longitude, latitude"),
]


@pytest.mark.parametrize(("name", "reader", "pattern"), CASES, ids=[c[0] for c in CASES])
def test_broken_file_gives_one_line_error(name, reader, pattern):
    """Each broken fixture raises FormatError naming the file, with the expected reason."""
    path = DATA / name
    with pytest.raises(FormatError, match=pattern) as info:
        reader(path)
    message = str(info.value)
    assert "\n" not in message
    assert message.startswith(str(path))


@pytest.mark.parametrize(
    "reader", [read_qgc_plan, read_wpl, read_setpoints, read_manifest, read_routes]
)
def test_missing_file_is_a_format_error(tmp_path, reader):
    """A file that does not exist is a FormatError naming it, not an OSError traceback."""
    with pytest.raises(FormatError, match="cannot read"):
        reader(tmp_path / "nothing-here")
